"""Rewrite an unfinished mcap recording (its writer killed, or out of disk) as a complete one.

An mcap is written in chunks: a recorder killed mid-way leaves every chunk it wrote, without
the summary, footer and ``metadata.yaml`` that readers want. mcap's stream reader reads the
records in file order up to the torn end; they are written again, bytes as they were, into a
complete rosbag2 recording. An unfinished sqlite3 recording has nothing to recover (rosbags
commits only when it closes).
"""

import logging
import shutil
from pathlib import Path

from wais_ros.core.bags.io import WRITE_ERRORS, BagWriter, is_incomplete
from wais_ros.core.bags.stream import mcap_file, stream_messages, writers_of
from wais_ros.core.bags.types import ros2_typestore
from wais_ros.core.errors import WaisError

logger = logging.getLogger(__name__)


def recover(path: str | Path, out: str | Path | None = None) -> tuple[Path, dict[str, int]]:
    """Write what an unfinished mcap recording holds to ``out`` (by default: in its place,
    or beside a bare ``.mcap`` file, named as it without the suffix).

    Returns the complete recording and its ``{topic: messages}``; WaisError when nothing in it
    is readable, or when a running process still writes it.
    """
    path = Path(path)
    if not path.exists():
        raise WaisError(f"recording not found: {path}")
    source = mcap_file(path)
    if not is_incomplete(path):
        raise WaisError(f"{path} is a complete recording: nothing to recover")
    writing = writers_of(source)
    if writing:  # replacing it would lose what its writer writes from now on
        raise WaisError(
            f"{path} is still being written (process {', '.join(map(str, writing))}): stop its "
            "writer first, or recover a copy"
        )
    in_place = out is None and path.is_dir()
    work = path.with_name(f".{path.name}.recovering")
    if out is not None:
        target = Path(out)
    elif in_place:  # written beside it, its mcap named as the recording's own, then moved over
        target = work / path.name
        try:
            work.mkdir()
        except OSError as exc:
            raise WaisError(f"cannot recover {path} in place: {work}: {exc.strerror}") from None
    else:  # a bare .mcap file gets a recording beside it
        target = source.with_suffix("")
    left: set[str] = set()
    store = ros2_typestore()
    try:
        with BagWriter(target, store=store) as writer:
            for topic, msgtype, stamp, data in stream_messages(source, store, left):
                writer.write_raw(topic, msgtype, stamp, data)
            if not writer.counts:
                raise WaisError(f"nothing readable in {source}: no complete chunk of messages")
    finally:
        if in_place and not target.exists():
            shutil.rmtree(work, ignore_errors=True)
    if left:
        logger.warning("%s: left, of a type not rebuildable: %s", source, ", ".join(sorted(left)))
    if in_place:
        try:
            shutil.rmtree(path)
            target.rename(path)
            work.rmdir()
        except WRITE_ERRORS as exc:
            raise WaisError(f"recovered into {target} but cannot replace {path}: {exc}") from exc
    return (path if in_place else target), dict(writer.counts)
