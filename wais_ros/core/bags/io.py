"""Open recordings for reading and write rosbag2 recordings, with errors a user can act on."""

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.store import Typestore

from wais_ros.core.bags.types import ros1_typestore, ros2_typestore
from wais_ros.core.errors import WaisError

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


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


@contextmanager
def _open(path: str | Path) -> Iterator[AnyReader]:
    """A reader of a rosbag2 or ROS 1 recording; every failure a WaisError naming the file."""
    path = _reader_path(Path(path))
    if not path.exists():
        raise WaisError(f"recording not found: {path}")
    try:
        with AnyReader([path], default_typestore=ros2_typestore()) as reader:
            yield reader
    except WaisError:
        raise
    except Exception as exc:  # rosbags raises several unrelated types for damaged files
        raise WaisError(f"cannot read recording {path}: {exc}") from exc


def _connections(reader: AnyReader, path: str | Path, topics: Iterable[str] | None) -> list:
    """The reader's connections on ``topics`` (all when None); WaisError if none of them."""
    if topics is None:
        return list(reader.connections)
    wanted = set(topics)
    connections = [c for c in reader.connections if c.topic in wanted]
    if not connections:
        present = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
        raise WaisError(
            f"{path} has none of the topics {', '.join(sorted(wanted))} (it has: {present})"
        )
    return connections


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Every message on ``topics`` (all when None) of a rosbag2 or ROS 1 recording, by time.

    WaisError when the recording is missing, unreadable, or has none of the asked topics.
    """
    with _open(path) as reader:
        for conn, stamp, raw in reader.messages(connections=_connections(reader, path, topics)):
            yield BagMessage(conn.topic, conn.msgtype, stamp, reader.deserialize(raw, conn.msgtype))


def read_raw(
    path: str | Path, topics: Iterable[str] | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, msgtype, stamp_ns, cdr_bytes)`` of a rosbag2 recording, by time, undecoded.

    For replaying bytes as they were recorded; ROS 1 bags are refused (convert them first).
    """
    if Path(path).suffix == ".bag":
        raise WaisError(f"{path} is a ROS 1 bag: convert it with `wais ingest {path} --out BAG`")
    with _open(path) as reader:
        for conn, stamp, raw in reader.messages(connections=_connections(reader, path, topics)):
            yield conn.topic, conn.msgtype, stamp, bytes(raw)


def topics_of(path: str | Path) -> dict[str, str]:
    """``{topic: msgtype}`` of a recording."""
    with _open(path) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


class BagWriter:
    """A rosbag2 recording (mcap or sqlite3, format version 8 as Jazzy's rosbag2 writes).

    ``write(topic, msgtype, stamp_ns, msg)`` serialises a rosbags message; ``write_raw`` takes
    serialised bytes. Connections are made on first use of a topic. :class:`Ros1BagWriter`
    writes a ROS 1 ``.bag`` the same way.
    """

    def __init__(
        self, path: str | Path, storage: str = "mcap", store: Typestore | None = None
    ) -> None:
        if storage not in STORAGES:
            raise WaisError(f"unknown storage '{storage}' (use mcap or sqlite3)")
        self._start(path, store or ros2_typestore())
        self._writer = Writer(self.path, version=8, storage_plugin=STORAGES[storage])

    def _start(self, path: str | Path, store: Typestore) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise WaisError(f"output already exists: {self.path}")
        self.store = store
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    def __enter__(self) -> "BagWriter":
        self._writer.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._writer.close()

    def write_raw(self, topic: str, msgtype: str, stamp_ns: int, data: bytes) -> None:
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.store)
            self._connections[topic] = conn
        self._writer.write(conn, int(stamp_ns), data)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def serialize(self, msg: Any, msgtype: str) -> bytes:
        return self.store.serialize_cdr(msg, msgtype)

    def write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any) -> None:
        self.write_raw(topic, msgtype, stamp_ns, self.serialize(msg, msgtype))


class Ros1BagWriter(BagWriter):
    """A ROS 1 ``.bag`` (as the WAIS dataset's), with ROS 1 types and serialisation."""

    def __init__(self, path: str | Path) -> None:
        self._start(path, ros1_typestore())
        self._writer = Ros1Writer(self.path)

    def serialize(self, msg: Any, msgtype: str) -> bytes:
        return self.store.serialize_ros1(msg, msgtype)
