"""What the fault tests share: small recordings made here, the shared capture, the CLI."""

import sys
from pathlib import Path

import numpy as np

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg

ROOT = Path(__file__).resolve().parents[1]
WAIS = [str(Path(sys.executable).parent / "wais")]
ODOM = "nav_msgs/msg/Odometry"
SHARED_PCAP = ROOT / ".." / "shared" / "data" / "nexmon_bcm4366c0_80mhz_example.pcap"


def odom(i: int) -> tuple[int, OdometrySample]:
    """The ``i``-th pose of a straight drive at 0.5 m/s, 50 Hz."""
    stamp = 1_000_000_000 + i * 20_000_000
    q = np.array([0.0, 0.0, 0.0, 1.0])
    return stamp, OdometrySample(stamp, np.array([0.01 * i, 0.0, 0.0]), q)


def write_odom(path: Path, n: int = 50, **kwargs) -> None:
    """A recording of ``n`` such poses on /odom."""
    kit = RosbagsKit()
    with BagWriter(path, **kwargs) as writer:
        for i in range(n):
            stamp, sample = odom(i)
            writer.write("/odom", ODOM, stamp, odometry_msg(kit, sample))


def trajectory_bag(path: Path, topic: str, n: int = 100, t0: int = 0, quaternion=None) -> Path:
    """Poses on ``topic`` from pose ``t0``; the middle one with ``quaternion`` if given."""
    kit = RosbagsKit()
    with BagWriter(path) as writer:
        for i in range(n):
            stamp, sample = odom(t0 + i)
            if quaternion is not None and i == n // 2:
                sample = OdometrySample(stamp, sample.position, np.asarray(quaternion, float))
            writer.write(topic, ODOM, stamp, odometry_msg(kit, sample))
    return path
