"""Rewrite an unfinished mcap recording (its writer killed, or out of disk) as a complete one.

An mcap is written in chunks: a recorder killed mid-way leaves every chunk it wrote, without
the summary, footer and ``metadata.yaml`` that readers want. mcap's stream reader reads the
records in file order up to the torn end; they are written again, bytes as they were, into a
complete rosbag2 recording. An unfinished sqlite3 recording has nothing to recover (rosbags
commits only when it closes).
"""

import logging
import shutil
import struct
from collections.abc import Iterator
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.typesys import TypesysError, get_types_from_msg
from rosbags.typesys.store import Typestore

from wais_ros.core.bags.io import WRITE_ERRORS, BagWriter
from wais_ros.core.bags.types import ros2_typestore
from wais_ros.core.errors import WaisError

logger = logging.getLogger(__name__)


def _mcap_file(path: Path) -> Path:
    if path.is_file():
        return path
    files = sorted(path.glob("*.mcap"))
    if not files:
        kind = (
            "an sqlite3 recording is written only when it closes"
            if any(path.glob("*.db3"))
            else "no .mcap file in it"
        )
        raise WaisError(f"nothing to recover in {path}: {kind}")
    if len(files) > 1:
        raise WaisError(f"{path} holds {len(files)} mcap files; recover one: {files[0]}")
    return files[0]


def _records(path: Path) -> Iterator[Schema | Channel | Message]:
    """The schemas, channels and messages of an mcap, in file order, up to its torn end."""
    with path.open("rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Schema | Channel | Message):
                    yield record
        except (McapError, struct.error, EOFError, ValueError):
            return  # the torn end: a partial record or chunk


def _register(store: Typestore, schema: Schema) -> bool:
    """Add a type the typestore lacks from its mcap schema (a single ``.msg``), if it can be."""
    if schema.encoding != "ros2msg":
        return False
    try:
        store.register(get_types_from_msg(schema.data.decode(), schema.name))
    except (TypesysError, UnicodeDecodeError):
        return False
    return True


def recover(path: str | Path, out: str | Path | None = None) -> tuple[Path, dict[str, int]]:
    """Write what an unfinished mcap recording holds to ``out`` (by default: in its place,
    or beside a bare ``.mcap`` file, named as it without the suffix).

    Returns the complete recording and its ``{topic: messages}``; WaisError when nothing in it
    is readable.
    """
    path = Path(path)
    if not path.exists():
        raise WaisError(f"recording not found: {path}")
    source = _mcap_file(path)
    in_place = out is None and path.is_dir()
    if out is None:  # a directory is replaced; a bare .mcap file gets a recording beside it
        out = path.with_name(f".{path.name}.recovering") if in_place else path.with_suffix("")
    target = Path(out)
    store = ros2_typestore()
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, str]] = {}
    with BagWriter(target, store=store) as writer:
        for record in _records(source):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                schema = schemas.get(record.schema_id)
                if schema is None:
                    continue
                if schema.name not in store.types and not _register(store, schema):
                    logger.warning(
                        "%s: type %s of %s unknown and not rebuildable: its messages are left",
                        source,
                        schema.name,
                        record.topic,
                    )
                    continue
                channels[record.id] = (record.topic, schema.name)
            elif record.channel_id in channels:
                topic, msgtype = channels[record.channel_id]
                writer.write_raw(topic, msgtype, record.log_time, record.data)
        if not writer.counts:
            raise WaisError(f"nothing readable in {source}: no complete chunk of messages")
    if in_place:
        try:
            shutil.rmtree(path)
            target.rename(path)
        except WRITE_ERRORS as exc:
            raise WaisError(f"recovered into {target} but cannot replace {path}: {exc}") from exc
    return (path if in_place else target), dict(writer.counts)
