"""Read an unfinished mcap recording (its writer killed, or out of disk) as far as it goes.

An mcap is written in chunks: a recorder killed mid-way leaves every chunk it wrote, without
the summary, footer and ``metadata.yaml`` that rosbags wants. mcap's stream reader reads the
records in file order up to the torn end. ``wais run``/``replay`` read such a recording this way
(with one warning), and ``wais recover`` writes what it holds again as a complete recording. An
unfinished sqlite3 recording holds nothing (rosbags commits only when it closes).
"""

import functools
import logging
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.typesys import TypesysError, get_types_from_msg
from rosbags.typesys.store import Typestore

from wais_ros.core.bags.types import ros2_typestore
from wais_ros.core.errors import WaisError

logger = logging.getLogger(__name__)

#: what a closed mcap ends with (its footer is followed by the magic again)
MAGIC = b"\x89MCAP0\r\n"


def mcap_file(path: Path) -> Path:
    """The one ``.mcap`` file of a recording (the path itself when it is a file)."""
    if path.is_file():
        if path.suffix != ".mcap":
            raise WaisError(f"{path} is not an .mcap file")
        return path
    files = sorted(path.glob("*.mcap"))
    if not files:
        kind = (
            "an sqlite3 recording is written only when it closes"
            if any(path.glob("*.db3"))
            else "no .mcap file in it"
        )
        raise WaisError(f"nothing readable in unfinished recording {path}: {kind}")
    if len(files) > 1:
        raise WaisError(f"{path} holds {len(files)} mcap files; name one: {files[0]}")
    return files[0]


def writers_of(path: Path) -> list[int]:
    """The other processes that hold ``path`` open for writing (Linux ``/proc``, those this user
    may look at): a recording in one of them is not torn but still being written."""
    target, found = str(path.resolve()), set()
    for fd_dir in Path("/proc").glob("[0-9]*/fd"):
        pid = int(fd_dir.parent.name)
        if pid == os.getpid():
            continue
        try:
            for fd in fd_dir.iterdir():
                if os.readlink(fd) != target:
                    continue
                flags = (fd_dir.parent / "fdinfo" / fd.name).read_text().split()
                if int(flags[flags.index("flags:") + 1], 8) & (os.O_WRONLY | os.O_RDWR):
                    found.add(pid)
        except (OSError, ValueError, IndexError):  # gone, or not ours to look at
            continue
    return sorted(found)


def _records(path: Path) -> Iterator[Schema | Channel | Message]:
    """The schemas, channels and messages of an mcap, in file order, up to its torn end."""
    try:
        stream = path.open("rb")
    except OSError as exc:
        raise WaisError(f"cannot read recording {path}: {exc.strerror or exc}") from None
    with stream:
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


def stream_messages(
    source: Path, store: Typestore, left: set[str] | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, msgtype, log_time_ns, cdr_bytes)`` of an mcap file, in file order.

    A type ``store`` lacks is rebuilt from the recording's schema; a topic whose type cannot be
    is skipped and named in ``left`` (as ``"topic (type)"``).
    """
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, str]] = {}
    for record in _records(source):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            schema = schemas.get(record.schema_id)
            if schema is None:
                continue
            if schema.name not in store.types and not _register(store, schema):
                if left is not None:
                    left.add(f"{record.topic} ({schema.name})")
                continue
            channels[record.id] = (record.topic, schema.name)
        elif record.channel_id in channels:
            topic, msgtype = channels[record.channel_id]
            yield topic, msgtype, record.log_time, bytes(record.data)


@dataclass(frozen=True)
class TornRecording:
    """What an unfinished mcap holds, from one pass over it: its topics, their message counts,
    the types rebuilt from its schemas, and whether its messages are in time order."""

    source: Path
    store: Typestore
    topics: dict[str, str]
    counts: dict[str, int]
    in_order: bool
    closed: bool
    left: frozenset[str]

    def messages(self, topics: set[str]) -> Iterator[tuple[str, str, int, bytes]]:
        """The messages on ``topics`` by time (sorted in memory only if the file is not)."""
        wanted = (m for m in stream_messages(self.source, self.store) if m[0] in topics)
        yield from wanted if self.in_order else sorted(wanted, key=lambda m: m[2])


@functools.lru_cache(maxsize=8)
def _scan(source: Path, size: int, _mtime_ns: int) -> TornRecording:
    """One pass over an unfinished mcap (cached per file state)."""
    store, left = ros2_typestore(), set[str]()
    topics: dict[str, str] = {}
    counts: dict[str, int] = {}
    in_order, last = True, -1
    for topic, msgtype, stamp, _ in stream_messages(source, store, left):
        topics[topic] = msgtype
        counts[topic] = counts.get(topic, 0) + 1
        in_order, last = in_order and stamp >= last, stamp
    if not counts:
        raise WaisError(f"nothing readable in {source}: its writer left no complete chunk")
    with source.open("rb") as stream:
        stream.seek(max(0, size - len(MAGIC)))
        closed = stream.read() == MAGIC
    return TornRecording(source, store, topics, counts, in_order, closed, frozenset(left))


_warned: set[tuple[Path, int, int]] = set()


def torn_recording(path: Path) -> TornRecording:
    """The unfinished mcap recording ``path`` (directory or file), read once; WaisError if
    nothing in it is readable. The first read of a file warns, in one line, what it holds."""
    source = mcap_file(path)
    stat = source.stat()
    key = (source, stat.st_size, stat.st_mtime_ns)
    torn = _scan(*key)
    if key not in _warned:
        _warned.add(key)
        state = "has no metadata.yaml" if torn.closed else "was not closed (writer killed?)"
        writing = writers_of(source)
        if writing:
            state = f"is still being written (process {', '.join(map(str, writing))})"
        skipped = f"; left (type not rebuildable): {', '.join(sorted(torn.left))}" * bool(torn.left)
        logger.warning(
            "recording %s %s: read %d messages, up to where it ends%s; `wais recover %s` "
            "repairs the file",
            path,
            state,
            sum(torn.counts.values()),
            skipped,
            path,
        )
    return torn
