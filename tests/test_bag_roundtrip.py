"""Every rf_msgs message survives rosbag2 (mcap, sqlite3) and ROS 1 bags written by rosbags."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Ros1Reader
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.typesys.store import Typestore

from tests.samples import rf_msgs_samples
from wais_ros.core.bags.io import BagWriter, read_messages, topics_of
from wais_ros.core.bags.types import ROS1_BEARING, msg_files, ros1_typestore, ros2_typestore
from wais_ros.core.errors import WaisError
from wais_ros.core.messages import frame_from_wifi

# ROS 1 MD5 sums of the WAIS dataset's messages (docs/FACTS.md section 3).
WAIS_MD5 = {
    "rf_msgs/msg/Wifi": "c6b3816e58324f4c826cc5e2cd4f2f3b",
    ROS1_BEARING: "967f0be24bd6e9e8f5c88973721bda70",
}


def test_every_installed_msg_file_has_a_sample():
    store = ros2_typestore()
    names = {f"rf_msgs/msg/{p.stem}" for p in msg_files("rf_msgs")}
    assert names == set(rf_msgs_samples(store))


def _same(a, b) -> bool:
    """Field by field, arrays exactly (dtype included), nested messages recursively."""
    if dataclasses.is_dataclass(a):
        return type(a).__name__ == type(b).__name__ and all(
            _same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
        )
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_rosbag2_round_trip(tmp_path: Path, storage: str):
    """The suite's BagWriter and read_messages give back every field, stamp and topic."""
    samples = rf_msgs_samples(ros2_typestore())
    bag = tmp_path / "bag"
    written = {}
    with BagWriter(bag, storage) as writer:
        for i, (msgtype, msg) in enumerate(samples.items()):
            writer.write(f"/t{i}", msgtype, 1000 + i, msg)
            written[f"/t{i}"] = (msgtype, 1000 + i)
    assert topics_of(bag) == {topic: msgtype for topic, (msgtype, _) in written.items()}
    read = list(read_messages(bag))
    assert [(m.topic, (m.msgtype, m.stamp_ns)) for m in read] == list(written.items())
    for m in read:
        assert _same(m.msg, samples[m.msgtype]), m.msgtype
    # the CSI a node gets out of the bag is the sample's, in the WiROS (Fortran) layout
    (wifi,) = [m.msg for m in read if m.msgtype == "rf_msgs/msg/Wifi"]
    sample = samples["rf_msgs/msg/Wifi"]
    expected = (sample.csi_real + 1j * sample.csi_imag).reshape((234, 4, 1), order="F")
    np.testing.assert_array_equal(frame_from_wifi(wifi).csi, expected)


def _one_message_bag(tmp_path: Path) -> Path:
    bag = tmp_path / "bag"
    with BagWriter(bag, "mcap") as writer:
        wifi = rf_msgs_samples(ros2_typestore())["rf_msgs/msg/Wifi"]
        writer.write("/t", "rf_msgs/msg/Wifi", 1, wifi)
    return bag


def test_a_damaged_recording_is_a_clear_error(tmp_path: Path):
    bag = tmp_path / "bag"
    with BagWriter(bag, "mcap") as writer:
        writer.write(
            "/t", "rf_msgs/msg/Wifi", 1, rf_msgs_samples(ros2_typestore())["rf_msgs/msg/Wifi"]
        )
    (data,) = bag.glob("*.mcap")
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    with pytest.raises(WaisError, match=rf"cannot read recording {bag}: .*magic"):
        list(read_messages(bag))
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    with pytest.raises(WaisError, match=r"cannot read recording .*YAML"):
        topics_of(bag)
    with pytest.raises(WaisError, match="recording not found"):
        topics_of(tmp_path / "missing")


def test_a_bug_under_the_reader_is_not_turned_into_a_user_error(tmp_path: Path, monkeypatch):
    bag = tmp_path / "bag"
    with BagWriter(bag, "mcap") as writer:
        writer.write(
            "/t", "rf_msgs/msg/Wifi", 1, rf_msgs_samples(ros2_typestore())["rf_msgs/msg/Wifi"]
        )

    def broken(self, rawdata, typename):
        raise TypeError("a bug")

    # the reader decodes with the typestore's own deserialiser (a damaged message is a drop)
    monkeypatch.setattr(Typestore, "deserialize_cdr", broken)
    with pytest.raises(TypeError, match="a bug"):
        list(read_messages(bag))


def test_ros1_bag_with_wais_names_and_md5(tmp_path: Path):
    store = ros1_typestore()
    samples = rf_msgs_samples(store)
    wais_names = {
        "/csi": "rf_msgs/msg/Wifi",
        "/aoa": ROS1_BEARING,
    }
    path = tmp_path / "wais.bag"
    with Ros1Writer(path) as writer:
        for topic, msgtype in wais_names.items():
            source = "rf_msgs/msg/Bearing" if msgtype == ROS1_BEARING else msgtype
            conn = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conn, 5_000, store.serialize_ros1(samples[source], msgtype))
    with Ros1Reader(path) as reader:
        digests = {c.msgtype: c.digest for c in reader.connections}
        assert digests == WAIS_MD5
        for conn, _, raw in reader.messages():
            msg = store.deserialize_ros1(raw, conn.msgtype)
            source = "rf_msgs/msg/Bearing" if conn.msgtype == ROS1_BEARING else conn.msgtype
            assert store.serialize_ros1(msg, conn.msgtype) == store.serialize_ros1(
                samples[source], conn.msgtype
            )
