"""What the fault tests share: small recordings made here, the shared capture, the CLI."""

import builtins
import errno
import io
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg

ROOT = Path(__file__).resolve().parents[1]
WAIS = [str(Path(sys.executable).parent / "wais")]
ODOM = "nav_msgs/msg/Odometry"
SHARED_PCAP = ROOT / ".." / "shared" / "data" / "nexmon_bcm4366c0_80mhz_example.pcap"
LIBRSF = ROOT / "tests" / "uwb" / "data" / "librsf-labyrinth" / "Indoor_UWB_Input.txt"


def odom(i: int) -> tuple[int, OdometrySample]:
    """The ``i``-th pose of a straight drive at 0.5 m/s, 50 Hz."""
    stamp = 1_000_000_000 + i * 20_000_000
    q = np.array([0.0, 0.0, 0.0, 1.0])
    return stamp, OdometrySample(stamp, np.array([0.01 * i, 0.0, 0.0]), q)


def hanyang_case(folder: Path) -> Path:
    """A small dynamic case of the Hanyang layout: two anchors, 50 ranges each, the truth."""
    folder.mkdir()
    head = "%time,field.stamp,field.id,field.x,field.y,field.z,field.distanceFromTag,field.rssi\n"
    for anchor, xyz in ((3, "2.5,-0.9,2.0"), (5, "2.5,0.9,2.0")):
        rows = [f"{t}00000000,{t}00000000,{anchor},{xyz},{5 + t / 100},-80" for t in range(50)]
        (folder / f"A{anchor}.csv").write_text(head + "\n".join(rows) + "\n")
    truth = [f"{t}00000000,{t / 10},0.0,0.0,0.0" for t in range(50)]
    (folder / "trajectory.csv").write_text("timestamp,x,y,z,heading\n" + "\n".join(truth) + "\n")
    return folder


def write_odom(path: Path, n: int = 50, **kwargs) -> None:
    """A recording of ``n`` such poses on /odom."""
    kit = RosbagsKit()
    with BagWriter(path, **kwargs) as writer:
        for i in range(n):
            stamp, sample = odom(i)
            writer.write("/odom", ODOM, stamp, odometry_msg(kit, sample))


def trajectory_bag(
    path: Path, topic: str, n: int = 100, t0: int = 0, position=None, quaternion=None
) -> Path:
    """Poses on ``topic`` from pose ``t0``; the middle one with ``position`` and ``quaternion``
    if given."""
    kit = RosbagsKit()
    with BagWriter(path) as writer:
        for i in range(n):
            stamp, sample = odom(t0 + i)
            if i == n // 2:
                xyz = sample.position if position is None else np.asarray(position, float)
                q = sample.orientation if quaternion is None else np.asarray(quaternion, float)
                sample = OdometrySample(stamp, xyz, q)
            writer.write(topic, ODOM, stamp, odometry_msg(kit, sample))
    return path


# --- a full disk for a `wais` command ---------------------------------------------------------

DISK_BYTES = 512 * 1024
_USERNS_MOUNT = (
    'mount -t tmpfs -o size={size} tmpfs "$0" && "$@"; status=$?; cp -a "$0/." "$0.seen"; '
    "exit $status"
)


class FullDisk:
    """A small disk (``size`` bytes) at ``path`` for ``wais`` commands, made the first way this
    machine allows:

    - ``mount``: a tmpfs mounted there (root, as CI runs);
    - ``userns``: a tmpfs mounted in a user and mount namespace of the command's own (unshare),
      its contents copied out to ``seen`` when the command ends (the mount ends with it);
    - ``inject``: the command run in a Python that fails every write under ``path`` past
      ``size`` bytes with ENOSPC (where neither is allowed).
    """

    MODES = ("mount", "userns", "inject")

    def __init__(self, path: Path, mode: str, size: int) -> None:
        self.path, self.mode, self.size = path, mode, size
        self.seen = path.with_name(path.name + ".seen") if mode == "userns" else path

    def wais(self, *args: str) -> list[str]:
        """The command line of ``wais ARGS`` with this disk under ``path``."""
        if self.mode == "mount":
            return [*WAIS, *args]
        if self.mode == "userns":
            self.seen.mkdir(exist_ok=True)
            unshare = ["unshare", "--user", "--map-root-user", "--mount", "sh", "-c"]
            script = _USERNS_MOUNT.format(size=self.size)
            return [*unshare, script, str(self.path), *WAIS, *args]
        return [sys.executable, __file__, str(self.path), str(self.size), *args]


def _can(command: list[str]) -> bool:
    try:
        return subprocess.run(command, capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@contextmanager
def full_disk(path: Path, mode: str | None = None, size: int = DISK_BYTES) -> Iterator[FullDisk]:
    """A :class:`FullDisk` at ``path`` (made), in ``mode`` or the first mode that works here;
    RuntimeError for a mode this machine does not allow."""
    path.mkdir()
    tmpfs = ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)]
    if mode in (None, "mount") and _can(tmpfs):
        try:
            yield FullDisk(path, "mount", size)
        finally:
            subprocess.run(["umount", "-l", str(path)], check=False)
        return
    userns = ["unshare", "--user", "--map-root-user", "--mount", *tmpfs]
    if mode in (None, "userns") and _can(userns):
        yield FullDisk(path, "userns", size)
        return
    if mode not in (None, "inject"):
        raise RuntimeError(f"a full disk by {mode} cannot be made here")
    yield FullDisk(path, "inject", size)


def _inject_enospc(folder: str, limit: int) -> None:
    """Make every file opened for writing under ``folder`` fail with ENOSPC past ``limit``
    bytes written in all (what a small disk does, short of the last partial write)."""
    real_open, written = io.open, [0]
    prefix = os.path.abspath(folder) + os.sep

    class Limited:
        def __init__(self, stream: Any) -> None:
            self._stream = stream

        def write(self, data: Any) -> int:
            n = len(data.encode()) if isinstance(data, str) else memoryview(data).nbytes
            if written[0] + n > limit:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            written[0] += n
            return self._stream.write(data)

        def __getattr__(self, name: str) -> Any:
            return getattr(self._stream, name)

        def __enter__(self) -> "Limited":
            return self

        def __exit__(self, *_exc: object) -> None:
            self._stream.close()

    def limited_open(file: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        stream = real_open(file, mode, *args, **kwargs)
        named = isinstance(file, str | bytes | os.PathLike)
        inside = named and os.path.abspath(os.fsdecode(file)).startswith(prefix)
        if inside and set(mode) & set("wax+"):
            return Limited(stream)
        return stream

    io.open = builtins.open = limited_open


if __name__ == "__main__":  # FullDisk's "inject" mode: faults.py FOLDER BYTES WAIS-ARGS...
    _inject_enospc(sys.argv[1], int(sys.argv[2]))
    from wais_ros.tools.cli.main import main

    sys.exit(main(sys.argv[3:]))


def counts_after_source_ends(node_class: Any, args: list[str], timeout_s: float) -> dict[str, int]:
    """Start a node in this process with ``args`` (rclpy's argv), wait up to ``timeout_s`` for
    its source thread to end, and return its counters; the node and rclpy are shut down after."""
    import rclpy

    rclpy.init(args=args)
    node = node_class()
    try:
        deadline = time.monotonic() + timeout_s
        while node._thread._thread.is_alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        return node._snapshot()
    finally:
        node.close()
        node.destroy_node()
        rclpy.shutdown()
