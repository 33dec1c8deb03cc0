"""Open recordings for reading and write rosbag2 recordings, with errors a user can act on."""

import hashlib
import logging
import shutil
import sqlite3
import struct
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import ReaderError as Ros1ReaderError
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag1 import WriterError as Ros1WriterError
from rosbags.rosbag2 import ReaderError, StoragePlugin, Writer, WriterError
from rosbags.serde import SerdeError
from rosbags.typesys import TypesysError
from rosbags.typesys.store import Typestore

from wais_ros.core.bags.stream import torn_recording
from wais_ros.core.bags.types import ros1_typestore, ros2_typestore
from wais_ros.core.counters import DROPPED, Counters
from wais_ros.core.errors import WaisError

logger = logging.getLogger(__name__)

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}

#: What a missing, damaged or foreign recording raises: rosbags' own errors, the file system's,
#: and the two a damaged byte gives in rosbags' decoders (lengths, strings). Anything else is a
#: bug and surfaces as itself.
READ_ERRORS = (
    AnyReaderError,
    ReaderError,
    Ros1ReaderError,
    SerdeError,
    TypesysError,
    OSError,
    struct.error,
    UnicodeDecodeError,
)
#: What one message whose bytes are damaged raises when it is deserialised.
DAMAGED = (SerdeError, struct.error, UnicodeDecodeError)
#: The drop reason of such a message, followed by its topic (``damaged_message/csi``).
DAMAGED_MESSAGE = "damaged_message"
WRITE_ERRORS = (WriterError, Ros1WriterError, SerdeError, TypesysError, OSError)
#: The file a rosbag2 recording holds while it is written, removed once it is complete.
INCOMPLETE = "INCOMPLETE"
FINGERPRINT_BYTES = 8 << 20


class BagMessage(NamedTuple):
    """One deserialised message of a recording, in recording order."""

    topic: str
    msgtype: str
    stamp_ns: int
    msg: Any


def _reader_path(path: Path) -> Path:
    """rosbags wants a rosbag2 *directory*; accept the ``.mcap``/``.db3`` file inside it too."""
    if (
        path.is_file()
        and path.suffix in (".mcap", ".db3")
        and (path.parent / "metadata.yaml").exists()
    ):
        return path.parent
    return path


def is_incomplete(path: Path) -> bool:
    """A rosbag2 recording whose writer never finished: the marker left, or data without
    ``metadata.yaml`` (a recorder killed before it was made, by another tool than ours)."""
    if path.is_file() and path.suffix == ".mcap":
        return not (path.parent / "metadata.yaml").exists()
    if not path.is_dir():
        return False
    data = [*path.glob("*.mcap"), *path.glob("*.db3")]
    return (path / INCOMPLETE).exists() or (bool(data) and not (path / "metadata.yaml").exists())


@contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Translate what a damaged or foreign recording raises into a WaisError naming it."""
    try:
        yield
    except READ_ERRORS as exc:
        raise WaisError(f"cannot read recording {path}: {exc}") from exc


def _unfinished(path: str | Path) -> Path | None:
    """The recording ``path`` for reading, or None when it is a complete one; WaisError if it is
    absent. An unfinished one is read through mcap's stream reader (:mod:`.stream`)."""
    path = _reader_path(Path(path))
    if not path.exists():
        raise WaisError(f"recording not found: {path}")
    return path if is_incomplete(path) else None


@contextmanager
def _open(path: str | Path) -> Iterator[AnyReader]:
    """A reader of a complete rosbag2 or ROS 1 recording; a damaged file is a WaisError."""
    path = _reader_path(Path(path))
    with _reading(path), AnyReader([path], default_typestore=ros2_typestore()) as reader:
        yield reader


def _wanted(present: dict[str, str], path: str | Path, topics: Iterable[str] | None) -> set[str]:
    """The topics of ``present`` asked for (all when None); WaisError if none of them."""
    if topics is None:
        return set(present)
    wanted = set(topics) & set(present)
    if not wanted:
        have = ", ".join(sorted(present)) or "none"
        raise WaisError(
            f"{path} has none of the topics {', '.join(sorted(set(topics)))} (it has: {have})"
        )
    return wanted


def _messages(path: str | Path, topics: Iterable[str] | None) -> Iterator[tuple[Any, ...]]:
    """``(topic, msgtype, stamp_ns, cdr_bytes, deserialize)`` of a recording, by time."""
    torn = _unfinished(path)
    if torn is not None:
        with _reading(torn):
            recording = torn_recording(torn)
            wanted = _wanted(recording.topics, path, topics)
            for topic, msgtype, stamp, raw in recording.messages(wanted):
                yield topic, msgtype, stamp, raw, recording.store.deserialize_cdr
        return
    with _open(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        wanted = _wanted(types, path, topics)
        connections = [c for c in reader.connections if c.topic in wanted]
        # the typestore's own decoder: AnyReader's wraps a damaged message's SerdeError
        store = reader.typestore
        deserialize = store.deserialize_cdr if reader.is2 else store.deserialize_ros1
        for conn, stamp, raw in reader.messages(connections=connections):
            yield conn.topic, conn.msgtype, stamp, raw, deserialize


class _Damaged:
    """Messages of a recording whose bytes do not deserialise: each one is left out and counted
    under ``dropped/damaged_message<topic>`` (in ``counters`` if given), and the first one is
    warned about (the first of ``counters``: a replay loop warns once, not once a pass), so that
    one bad record does not end a long run."""

    def __init__(self, path: Path, counters: Counters | None) -> None:
        self.path = path
        self.counters = counters if counters is not None else Counters("recording")

    def decode(
        self, topic: str, msgtype: str, stamp_ns: int, raw: Any, deserialize: Callable[..., Any]
    ) -> Any:
        """The message, or None when its bytes are damaged."""
        try:
            return deserialize(raw, msgtype)
        except DAMAGED as exc:
            prefix = DROPPED + DAMAGED_MESSAGE
            if not any(k.startswith(prefix) for k in self.counters.snapshot()):
                logger.warning(
                    "recording %s: a %s message at %d ns does not deserialise (%s): left out; "
                    "any others are left out too and counted per topic",
                    self.path,
                    topic,
                    stamp_ns,
                    exc,
                )
            self.counters.drop(DAMAGED_MESSAGE + topic)
            return None


def read_messages(
    path: str | Path, topics: Iterable[str] | None = None, damaged: Counters | None = None
) -> Iterator[BagMessage]:
    """Every message on ``topics`` (all when None) of a rosbag2 or ROS 1 recording, by time.

    An unfinished mcap (its writer killed) is read up to where it ends, with one warning.
    A message whose bytes do not deserialise is left out, counted in ``damaged``
    (``dropped/damaged_message<topic>``) and warned about once. WaisError when the recording
    is missing, unreadable, or has none of the asked topics.
    """
    check = _Damaged(Path(path), damaged)
    with _reading(Path(path)):
        for topic, msgtype, stamp, raw, deserialize in _messages(path, topics):
            msg = check.decode(topic, msgtype, stamp, raw, deserialize)
            if msg is not None:
                yield BagMessage(topic, msgtype, stamp, msg)


def read_raw(
    path: str | Path, topics: Iterable[str] | None = None, damaged: Counters | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, msgtype, stamp_ns, cdr_bytes)`` of a rosbag2 recording, by time, undecoded.

    For replaying bytes as they were recorded; ROS 1 bags are refused (convert them first).
    With ``damaged``, each message is deserialised first and one that does not is left out,
    counted there and warned about as by :func:`read_messages`; without, bytes pass unchecked.
    """
    if Path(path).suffix == ".bag":
        raise WaisError(f"{path} is a ROS 1 bag: convert it with `wais ingest {path} --out BAG`")
    check = None if damaged is None else _Damaged(Path(path), damaged)
    for topic, msgtype, stamp, raw, deserialize in _messages(path, topics):
        if check is None or check.decode(topic, msgtype, stamp, raw, deserialize) is not None:
            yield topic, msgtype, stamp, bytes(raw)


def recording_fingerprint(path: str | Path) -> str:
    """What tells recordings apart, cheaply: each data file's size and its first and last
    ``FINGERPRINT_BYTES`` (not its name: a copy is the same recording). A run keeps its input's,
    so that ``wais eval`` can tell that a reference is the recording the run read."""
    path = _reader_path(Path(path))
    if not path.exists():
        raise WaisError(f"recording not found: {path}")
    if path.is_dir():
        files = sorted(f for f in path.iterdir() if f.suffix in (".mcap", ".db3", ".zstd"))
    else:
        files = [path]
    digest = hashlib.sha256()
    try:
        for file in files:
            size = file.stat().st_size
            digest.update(f"{file.suffix} {size}\n".encode())
            with file.open("rb") as stream:
                digest.update(stream.read(FINGERPRINT_BYTES))
                stream.seek(max(FINGERPRINT_BYTES, size - FINGERPRINT_BYTES))
                digest.update(stream.read())
    except OSError as exc:
        raise WaisError(f"cannot read recording {path}: {exc}") from exc
    return digest.hexdigest()[:16]


def topics_of(path: str | Path) -> dict[str, str]:
    """``{topic: msgtype}`` of a recording (of an unfinished mcap: those it has messages on)."""
    torn = _unfinished(path)
    if torn is not None:
        with _reading(torn):
            return dict(torn_recording(torn).topics)
    with _open(path) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


class BagWriter:
    """A rosbag2 recording (mcap or sqlite3, format version 8 as Jazzy's rosbag2 writes).

    ``write(topic, msgtype, stamp_ns, msg)`` serialises a rosbags message; ``write_raw`` takes
    serialised bytes. Connections are made on first use of a topic. :class:`Ros1BagWriter`
    writes a ROS 1 ``.bag`` the same way.

    Nothing half-written passes for complete: while it is written the recording holds an
    ``INCOMPLETE`` marker (readers warn that it was not closed) and ``metadata.yaml`` comes
    only with a clean close. A failed write is a WaisError; leaving the block with an error
    removes the output, or with ``keep_partial`` (a live recording: what came is worth
    keeping) leaves it marked, for ``wais recover``.
    """

    def __init__(
        self,
        path: str | Path,
        storage: str = "mcap",
        store: Typestore | None = None,
        keep_partial: bool = False,
    ) -> None:
        if storage not in STORAGES:
            raise WaisError(f"unknown storage '{storage}' (use mcap or sqlite3)")
        self._start(path, store or ros2_typestore())
        self.keep_partial = keep_partial
        self._writer: Writer | Ros1Writer = Writer(
            self.path, version=8, storage_plugin=STORAGES[storage]
        )

    def _start(self, path: str | Path, store: Typestore) -> None:
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            unfinished = " (an unfinished recording: remove it first)" * is_incomplete(self.path)
            raise WaisError(f"output already exists: {self.path}{unfinished}")
        self.store = store
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.keep_partial = False

    def _fail(self, exc: BaseException) -> WaisError:
        return WaisError(f"cannot write recording {self.path}: {exc}")

    def __enter__(self) -> "BagWriter":
        try:
            self._writer.open()
            if self.path.is_dir():
                (self.path / INCOMPLETE).write_text("being written, or its writer failed\n")
        except WRITE_ERRORS as exc:
            self._abort()
            raise self._fail(exc) from exc
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is not None:
            self._abort()
            return
        try:
            self._writer.close()
            if self.path.is_dir():
                (self.path / INCOMPLETE).unlink()
        except WRITE_ERRORS as error:
            self._abort()
            raise self._fail(error) from error

    def _abort(self) -> None:
        """Close the files without completing them; remove them unless ``keep_partial``."""
        # Duck-typed: a rosbag2 storage plugin (sqlite3, mcap) or the ROS 1 writer itself.
        handle: Any = getattr(self._writer, "storage", None) or self._writer
        with suppress(OSError, sqlite3.Error):
            if hasattr(handle, "abort"):  # sqlite3: roll back
                handle.abort()
            elif getattr(handle, "bio", None) is not None:  # mcap, ROS 1: keep what is flushed
                handle.bio.close()
        if self.keep_partial:
            return
        if self.path.is_dir():
            shutil.rmtree(self.path, ignore_errors=True)
        else:  # (an output inside a file was never made: nothing to remove)
            with suppress(FileNotFoundError, NotADirectoryError):
                self.path.unlink()

    def write_raw(self, topic: str, msgtype: str, stamp_ns: int, data: bytes | memoryview) -> None:
        try:
            conn = self._connections.get(topic)
            if conn is None:
                conn = self._writer.add_connection(topic, msgtype, typestore=self.store)
                self._connections[topic] = conn
            self._writer.write(conn, int(stamp_ns), data)
        except WRITE_ERRORS as exc:
            raise self._fail(exc) from exc
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def serialize(self, msg: Any, msgtype: str) -> memoryview:
        return self.store.serialize_cdr(msg, msgtype)

    def write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any) -> None:
        try:
            data = self.serialize(msg, msgtype)
        except (struct.error, SerdeError) as exc:  # a stamp past 2038, a count beyond its type
            raise WaisError(
                f"cannot write recording {self.path}: a {topic} message at {stamp_ns} ns holds "
                f"a value its type cannot ({exc})"
            ) from None
        self.write_raw(topic, msgtype, stamp_ns, data)


class Ros1BagWriter(BagWriter):
    """A ROS 1 ``.bag`` (as the WAIS dataset's), with ROS 1 types and serialisation."""

    def __init__(self, path: str | Path) -> None:
        self._start(path, ros1_typestore())
        self._writer = Ros1Writer(self.path)

    def serialize(self, msg: Any, msgtype: str) -> memoryview:
        return self.store.serialize_ros1(msg, msgtype)
