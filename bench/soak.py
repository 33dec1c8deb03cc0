"""Memory over a robot's shift: the Wi-Fi graph on a long drive, RSS sampled as it goes.

A robot drives laps of a 20 m x 10 m hall with six APs for two simulated hours (odometry at
10 Hz with a slow yaw drift, a bearing per AP every 0.5 s), fed to the graph as a live node is
(offline, as fast as it goes). Once the fixed lag has filled, what the graph keeps must stop
growing: the target is <= 0.5 kB/s of RSS growth (a least-squares slope over the samples
after the lag), so that a composed node stays flat over a shift.

    python -m bench.soak [--hours 2] [--publish-path]

``--publish-path`` also builds the ``/wais/path`` content at every keyframe, as the node does.
"""

import argparse
import gc
import resource
import sys
import time

import numpy as np

from wais_ros.core.geometry import azimuth_in_frame, pose_from_xyzrpy, pose_matrix
from wais_ros.core.measurements import BearingMeasurement, OdometrySample
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph

TARGET_KB_PER_S = 0.5
ODOM_HZ = 10.0
SPEED = 0.8  # m/s
HALL = (20.0, 10.0)
APS = [(2.0, 2.0, 2.5), (18.0, 2.0, 2.0), (18.0, 8.0, 2.8), (2.0, 8.0, 2.2), (10.0, -1.0, 2.4)]
APS += [(10.0, 11.0, 2.6)]
RADIO = [0.1, 0.0, 0.4, 0.0, 0.0, 0.3]
SAMPLE_EVERY_S = 60.0


def _lap_pose(s: float) -> tuple[float, float, float]:
    """Position and heading at arc length ``s`` round the hall's inner rectangle (1 m in)."""
    w, h = HALL[0] - 2.0, HALL[1] - 2.0
    s %= 2 * (w + h)
    for length, start, heading in (
        (w, (1.0, 1.0), 0.0),
        (h, (1.0 + w, 1.0), np.pi / 2),
        (w, (1.0 + w, 1.0 + h), np.pi),
        (h, (1.0, 1.0 + h), -np.pi / 2),
    ):
        if s <= length:
            return start[0] + s * np.cos(heading), start[1] + s * np.sin(heading), heading
        s -= length
    raise AssertionError("unreachable")


def _quaternion(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])


def _rss_kb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 1e3


Sample = tuple[float, float, int]


def soak(hours: float, publish_path: bool, seed: int = 0) -> tuple[float, list[Sample]]:
    """RSS growth (kB/s) after the lag fills, and the samples (sim s, RSS kB, keyframes)."""
    rng = np.random.default_rng(seed)
    config = GraphConfig(radio_pose=RADIO)
    graph = WifiGraph(config)
    radio = pose_from_xyzrpy(RADIO)
    macs = [bytes([2, 0x50, 0xA1, 0, 0, i]) for i in range(len(APS))]
    dt_ns = round(1e9 / ODOM_HZ)
    n = round(hours * 3600 * ODOM_HZ)
    drift_x = drift_y = drift_yaw = 0.0
    samples: list[Sample] = []
    next_sample = SAMPLE_EVERY_S
    for i in range(n):
        stamp = 10**9 + i * dt_ns
        t = i / ODOM_HZ
        x, y, yaw = _lap_pose(SPEED * t)
        drift_yaw += 0.0005 / ODOM_HZ + rng.normal(0.0, 2e-4)
        drift_x += rng.normal(0.0, 2e-3)
        drift_y += rng.normal(0.0, 2e-3)
        c, s = np.cos(drift_yaw), np.sin(drift_yaw)
        odom = OdometrySample(
            stamp_ns=stamp,
            position=np.array([c * x - s * y + drift_x, s * x + c * y + drift_y, 0.0]),
            orientation=_quaternion(yaw + drift_yaw),
        )
        if i % round(ODOM_HZ / 2) == 0:  # each AP every 0.5 s, arriving 0.3 s late below
            true = pose_matrix(np.array([x, y, 0.0]), _quaternion(yaw)) @ radio
            for mac, ap in zip(macs, APS, strict=True):
                aoa = azimuth_in_frame(true, np.array(ap)) + rng.normal(0.0, np.radians(5.0))
                graph.add_bearing(
                    BearingMeasurement(
                        stamp_ns=stamp - 3 * dt_ns,
                        txmac=mac,
                        aoa=float(np.pi - np.mod(np.pi - aoa, 2 * np.pi)),
                        rssi=[-50],
                        sigma=np.radians(5.0),
                        confidence=0.9,
                    )
                )
        keyframes = len(graph.update_times_s)
        graph.add_odometry(odom)
        if publish_path and len(graph.update_times_s) != keyframes:
            graph.path()
        if t >= next_sample:
            next_sample += SAMPLE_EVERY_S
            gc.collect()
            samples.append((t, _rss_kb(), len(graph.update_times_s)))
    after = np.array([(t, kb) for t, kb, _ in samples if t >= 2 * config.fixed_lag])
    slope = float(np.polyfit(after[:, 0], after[:, 1], 1)[0]) if len(after) >= 3 else np.nan
    return slope, samples


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=2.0)
    parser.add_argument("--publish-path", action="store_true")
    args = parser.parse_args(argv if argv is not None else [])
    start = time.perf_counter()
    slope, samples = soak(args.hours, args.publish_path)
    wall = time.perf_counter() - start
    for t, kb, keyframes in samples[:: max(1, len(samples) // 12)]:
        print(f"  t={t / 60:5.0f} min  RSS {kb / 1e3:7.1f} MB  keyframes {keyframes}")
    ok = slope <= TARGET_KB_PER_S
    print(
        f"RSS growth after the lag: {slope:.2f} kB/s (target <= {TARGET_KB_PER_S}) "
        f"{'ok' if ok else 'MISSED'}; {args.hours:g} h simulated in {wall:.0f} s"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
