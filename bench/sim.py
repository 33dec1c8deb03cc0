"""Simulator benchmark: ``office`` generates in <= 60 s, stays < 500 MB and reads back.

The baseline measured in the same run is reading the recording back (rosbags, every message
deserialised), so the generation figure is also given relative to this machine's I/O speed.
"""

import shutil
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader

from wais_ros.core.bags.io import read_messages
from wais_ros.tools.sim import simulate

TARGET_GENERATION_S = 60.0
TARGET_OFFICE_MB = 500.0
TARGET_SMALL_MB = 20.0


def _read_back(path: Path) -> tuple[float, int]:
    start = time.perf_counter()
    n = sum(1 for _ in read_messages(path))
    return time.perf_counter() - start, n


def _mcap_count(path: Path) -> int:
    with open(next(path.glob("*.mcap")), "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


def main() -> int:
    failed = False
    rows = []
    with tempfile.TemporaryDirectory(prefix="wais-bench-sim-") as tmp:
        for name, size_target in (("small", TARGET_SMALL_MB), ("office", TARGET_OFFICE_MB)):
            s = simulate(name, 0, Path(tmp) / name)
            read_s, n_read = _read_back(s.path)
            n_mcap = _mcap_count(s.path)
            mb = s.bytes / 1e6
            time_ok = name != "office" or s.generation_s <= TARGET_GENERATION_S
            size_ok = mb < size_target
            read_ok = n_read == n_mcap > 0
            failed |= not (time_ok and size_ok and read_ok)
            frames = sum(s.frames_per_ap.values())
            rows.append((name, s, read_s, n_read, n_mcap, mb, size_target, frames))
            print(
                f"\n{name}: {s.duration_s:.0f} s recorded, {s.distance_m:.0f} m driven, "
                f"{frames} CSI frames ({frames / s.duration_s:.1f}/s), "
                f"odometry-only median error {s.odometry_ate_median_m:.2f} m"
            )
            for mac, count in s.frames_per_ap.items():
                nlos = 100 * s.nlos_fraction_per_ap[mac]
                nlos_frames = 100 * s.nlos_fraction_received_per_ap[mac]
                print(
                    f"  AP {mac}: {count:5d} frames, NLOS {nlos:4.0f}% of the time "
                    f"({nlos_frames:.0f}% of frames)"
                )
            shutil.rmtree(s.path)  # office is ~370 MB: do not keep two on disk
    print(f"\n{'scenario':<8} {'figure':<36} {'value':>10} {'target':>10}")
    for name, s, read_s, n_read, n_mcap, mb, size_target, _ in rows:
        figures = [
            ("generation (s)", f"{s.generation_s:.1f}", "<= 60" if name == "office" else "-"),
            ("generation / rosbags read-back", f"{s.generation_s / read_s:.2f}", "-"),
            ("recorded time / generation time", f"{s.duration_s / s.generation_s:.1f}", "-"),
            ("size (MB)", f"{mb:.1f}", f"< {size_target:.0f}"),
            ("messages read: rosbags / mcap", f"{n_read}/{n_mcap}", "equal"),
        ]
        for figure, value, target in figures:
            print(f"{name:<8} {figure:<36} {value:>10} {target:>10}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
