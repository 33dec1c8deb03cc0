"""Every rf_msgs message survives rosbag2 (mcap, sqlite3) and ROS 1 bags written by rosbags."""

from pathlib import Path

import pytest
from rosbags.rosbag1 import Reader as Ros1Reader
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from tests.samples import rf_msgs_samples
from wais_ros.core.bags.types import ROS1_BEARING, msg_files, ros1_typestore, ros2_typestore

# ROS 1 MD5 sums of the WAIS dataset's messages (FACTS.md section 3).
WAIS_MD5 = {
    "rf_msgs/msg/Wifi": "c6b3816e58324f4c826cc5e2cd4f2f3b",
    ROS1_BEARING: "967f0be24bd6e9e8f5c88973721bda70",
}


def test_every_installed_msg_file_has_a_sample():
    store = ros2_typestore()
    names = {f"rf_msgs/msg/{p.stem}" for p in msg_files("rf_msgs")}
    assert names == set(rf_msgs_samples(store))


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_rosbag2_round_trip(tmp_path: Path, storage: StoragePlugin):
    store = ros2_typestore()
    samples = rf_msgs_samples(store)
    bag = tmp_path / "bag"
    with Writer(bag, version=8, storage_plugin=storage) as writer:
        for i, (msgtype, msg) in enumerate(samples.items()):
            conn = writer.add_connection(f"/t{i}", msgtype, typestore=store)
            writer.write(conn, 1000 + i, store.serialize_cdr(msg, msgtype))
    seen = {}
    with Reader(bag) as reader:
        for conn, timestamp, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            assert store.serialize_cdr(msg, conn.msgtype) == store.serialize_cdr(
                samples[conn.msgtype], conn.msgtype
            )
            seen[conn.msgtype] = timestamp
    assert set(seen) == set(samples)
    wifi = samples["rf_msgs/msg/Wifi"]
    assert wifi.csi_real.shape == (936,)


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
