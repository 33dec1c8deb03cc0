"""Wi-Fi graph benchmark: accuracy against odometry alone and the batch optimum, update times.

On the simulator's ``office`` and ``corridor`` recordings (generated into a temporary folder),
with bearings computed from the recording's ground truth plus noise and outliers (the graph's
own input model; the lead measures the final figures with the processing node's bearings).
Every figure is a ratio against a baseline measured in the same run, its target beside it.

Then ``office-uwb`` (issue 14): the same office with seven surveyed UWB anchors and the
simulator's ranges (NLOS through walls), fed beside the same kind of bearings. Wi-Fi alone, UWB
alone and both, each with odometry: ATE median, the similarity scale of the path (the scale
error azimuth bearings cannot observe) and the update median against Wi-Fi alone in this run;
both again with the range scale state (``uwb_range_scale``).

    python -m bench.graph [--keep DIR] [--outliers 0.2] [--sigma-deg 5]
"""

import argparse
import dataclasses
import resource
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wais_ros.core.bags.io import read_messages
from wais_ros.core.config import load_config, read_params_file
from wais_ros.core.geometry import azimuth_in_frame, pose_from_xyzrpy, pose_matrix
from wais_ros.core.measurements import AccessPointEstimate, BearingMeasurement, OdometrySample
from wais_ros.core.messages import aps_from_map, odometry_from_msg
from wais_ros.core.trajectory import PoseTrajectory
from wais_ros.core.uwb import UwbRangeMeasurement, range_from_msg
from wais_ros.tools.evaluation.trajectory import ap_errors, associate, trajectory_errors
from wifi_graph_node.ap_map import save_ap_map
from wifi_graph_node.batch import batch_optimum
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph

BEARING_PERIOD_NS = 500_000_000
BEARING_LATENCY_NS = 400_000_000  # a window's centre stamp arrives this much later

#: a figure's row: its name, value, target and "ok" / "MISSED" / "reported"
Row = tuple[str, float | None, str, str]
#: a run of evaluate_uwb: its label, the bearings, the ranges and the config's overrides
Variant = tuple[str, list[BearingMeasurement], Sequence[UwbRangeMeasurement], dict[str, Any]]


@dataclasses.dataclass
class Recording:
    odom: list[OdometrySample]
    truth: list[OdometrySample]
    aps: list[AccessPointEstimate]
    config: GraphConfig
    duration_s: float


def load(path: Path) -> Recording:
    odom: list[OdometrySample] = []
    truth: list[OdometrySample] = []
    aps: list[AccessPointEstimate] | None = None
    for m in read_messages(path, ["/odom", "/ground_truth", "/ground_truth/access_points"]):
        if m.topic == "/odom":
            odom.append(odometry_from_msg(m.msg))
        elif m.topic == "/ground_truth":
            truth.append(odometry_from_msg(m.msg))
        elif aps is None:
            aps = aps_from_map(m.msg)
    config = load_config(GraphConfig, path / "params.yaml", "wifi_graph_node")
    config = dataclasses.replace(config, batch_history=True)  # for the batch optimum
    duration_s = (odom[-1].stamp_ns - odom[0].stamp_ns) / 1e9
    return Recording(odom, truth, aps or [], config, duration_s)


def truth_bearings(
    rec: Recording, sigma_deg: float, outliers: float, seed: int = 0
) -> list[BearingMeasurement]:
    """Each AP's azimuth in the radio frame from the true pose, every 0.5 s, noisy."""
    rng = np.random.default_rng(seed)
    radio = pose_from_xyzrpy(rec.config.radio_pose)
    stamps = np.array([t.stamp_ns for t in rec.truth])
    out = []
    for j, ap in enumerate(rec.aps):
        t = stamps[0] + BEARING_PERIOD_NS + j * BEARING_PERIOD_NS // len(rec.aps)
        while t < stamps[-1]:
            i = min(int(np.searchsorted(stamps, t)), len(stamps) - 1)
            T = pose_matrix(rec.truth[i].position, rec.truth[i].orientation) @ radio
            aoa = azimuth_in_frame(T, ap.position) + rng.normal(0.0, np.radians(sigma_deg))
            if rng.random() < outliers:
                aoa = rng.uniform(-np.pi, np.pi)
            distance = float(np.linalg.norm(ap.position - T[:3, 3]))
            out.append(
                BearingMeasurement(
                    stamp_ns=int(stamps[i]),
                    txmac=ap.txmac,
                    aoa=float(np.pi - np.mod(np.pi - aoa, 2 * np.pi)),
                    rssi=[round(-35 - 20 * np.log10(max(distance, 0.5)))],
                    sigma=np.radians(sigma_deg),
                    confidence=0.9,
                )
            )
            t += BEARING_PERIOD_NS
    return sorted(out, key=lambda b: (b.stamp_ns, b.txmac))


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 1e6


def run(
    rec: Recording,
    bearings: list[BearingMeasurement],
    config: GraphConfig,
    ranges: Sequence[UwbRangeMeasurement] = (),
) -> tuple[WifiGraph, list[OdometrySample], float]:
    """Feed the graph as a live system would (bearings, then UWB ranges, each arriving
    ``BEARING_LATENCY_NS`` after its stamp); returns (graph, real-time, memory MB/s)."""
    graph = WifiGraph(config)
    events = sorted(
        [(b.stamp_ns + BEARING_LATENCY_NS, 0, i) for i, b in enumerate(bearings)]
        + [(r.stamp_ns + BEARING_LATENCY_NS, 1, i) for i, r in enumerate(ranges)]
    )
    realtime, k = [], 0
    quarter = len(rec.odom) // 4
    rss_at, t_at = 0.0, 0  # at the first quarter
    for n, o in enumerate(rec.odom):
        while k < len(events) and events[k][0] <= o.stamp_ns:
            _, kind, i = events[k]
            if kind == 0:
                graph.add_bearing(bearings[i])
            else:
                graph.add_range(ranges[i])
            k += 1
        corrected = graph.add_odometry(o)
        if corrected is not None:
            realtime.append(corrected)
        if n == quarter:
            rss_at, t_at = _rss_mb(), o.stamp_ns
    growth = (_rss_mb() - rss_at) / ((rec.odom[-1].stamp_ns - t_at) / 1e9)
    return graph, realtime, growth


def _row(name: str, value: float | None, target: str, ok: bool | np.bool_ | None) -> Row:
    """``ok`` None: reported, not a target (the corridor, honestly, whatever it is)."""
    return (name, value, target, "reported" if ok is None else "ok" if ok else "MISSED")


def evaluate(
    name: str, rec: Recording, bearings: list[BearingMeasurement], hard: bool
) -> list[Row]:
    start = time.perf_counter()
    graph, realtime, growth = run(rec, bearings, rec.config)
    wall = time.perf_counter() - start
    odom = trajectory_errors(rec.odom, rec.truth)
    ours = trajectory_errors(realtime, rec.truth)
    smoothed = trajectory_errors(graph.path(), rec.truth)
    batch = batch_optimum(graph)
    best = trajectory_errors(batch.path, rec.truth)
    aps = ap_errors(graph.access_points(), rec.aps)
    ap_median = aps["ap_error_median_m"]
    updates = np.array(graph.update_times_s) * 1e3
    thirds = [float(np.median(u)) for u in np.array_split(updates, 3)]
    print(f"\n{name}: {rec.duration_s:.0f} s, {len(rec.odom)} odometry, {len(bearings)} bearings")
    print("  accuracy            odometry   real-time   smoothed   batch optimum")
    for key, label in (
        ("ate_median_m", "ATE median (m)"),
        ("ate_p90_m", "ATE p90 (m)"),
        ("ate_rmse_m", "ATE RMSE (m)"),
        ("ate_se2_median_m", "ATE SE(2) med (m)"),
        ("orientation_median_deg", "orient. median (deg)"),
    ):
        print(
            f"  {label:20s} {odom[key]:8.2f} {ours[key]:11.2f} {smoothed[key]:10.2f}"
            f" {best[key]:15.2f}"
        )
    print(
        f"  AP error median (m): real-time {aps['ap_error_median_m']:.2f}, "
        f"batch {ap_errors(batch.access_points, rec.aps)['ap_error_median_m']:.2f}; "
        f"updates: median {np.median(updates):.2f} ms, p99 {np.percentile(updates, 99):.2f} ms, "
        f"thirds {thirds[0]:.2f}/{thirds[1]:.2f}/{thirds[2]:.2f} ms; run {wall:.1f} s "
        f"({rec.duration_s / wall:.0f}x real time); drops {graph.counters.dropped()}"
    )
    gain = odom["ate_median_m"] / ours["ate_median_m"]
    vs_batch = ours["ate_median_m"] / best["ate_median_m"]
    figures = [
        ("odometry / ours ATE median", gain, ">= 3x", gain >= 3),
        ("ours / batch ATE median", vs_batch, "<= 1.3x", vs_batch <= 1.3),
        ("ATE median (m)", ours["ate_median_m"], "<= 0.5", ours["ate_median_m"] <= 0.5),
        ("ATE p90 (m)", ours["ate_p90_m"], "<= 1.0", ours["ate_p90_m"] <= 1.0),
        (
            "orientation median (deg)",
            ours["orientation_median_deg"],
            "<= 2",
            ours["orientation_median_deg"] <= 2,
        ),
        ("AP error median (m)", ap_median, "<= 1", ap_median is not None and ap_median <= 1),
    ]
    rows = [_row(f"{name}: {f}", v, t, ok if hard else None) for f, v, t, ok in figures]
    if hard:
        trend = thirds[2] / thirds[0]
        rows += [
            _row(
                f"{name}: update median (ms)",
                float(np.median(updates)),
                "<= 5",
                np.median(updates) <= 5,
            ),
            _row(
                f"{name}: update p99 (ms)",
                float(np.percentile(updates, 99)),
                "<= 50",
                np.percentile(updates, 99) <= 50,
            ),
            _row(f"{name}: update last/first third", trend, "<= 1.5 (no trend)", trend <= 1.5),
            _row(f"{name}: memory growth (MB/s)", growth, "<= 0.1", growth <= 0.1),
        ]
    return rows


def ap_start_far_off(
    rec: Recording, bearings: list[BearingMeasurement], offset_m: float, tmp: Path
) -> Row:
    """Every AP starts ``offset_m`` off (a map with sigma 10 m); error after the run."""
    moved = [
        dataclasses.replace(
            ap, position=ap.position + np.array([offset_m, 0.0, 0.0]), covariance=np.eye(3) * 100
        )
        for ap in rec.aps
    ]
    path = tmp / f"moved_{offset_m:.0f}.yaml"
    save_ap_map(path, moved, "map")
    config = dataclasses.replace(rec.config, ap_map_file=str(path))
    graph = WifiGraph(config)
    k = 0
    for o in rec.odom:
        while k < len(bearings) and bearings[k].stamp_ns + BEARING_LATENCY_NS <= o.stamp_ns:
            graph.add_bearing(bearings[k])
            k += 1
        graph.add_odometry(o)
    error = ap_errors(graph.access_points(), rec.aps)["ap_error_median_m"]
    return _row(
        f"office: APs started {offset_m:.0f} m off -> AP error (m)",
        error,
        "<= 1",
        error is not None and error <= 1,
    )


def similarity_scale(estimate: list[OdometrySample], truth: list[OdometrySample]) -> float:
    """The scale of the least-squares similarity (Umeyama, planar) taking the path onto the
    truth: below 1, the path is that much too long."""
    est, ref = associate(PoseTrajectory.from_samples(estimate), PoseTrajectory.from_samples(truth))
    a = est.positions[:, :2] - est.positions[:, :2].mean(axis=0)
    b = ref.positions[:, :2] - ref.positions[:, :2].mean(axis=0)
    u, singular, vt = np.linalg.svd(b.T @ a)
    sign = np.diag([1.0, np.sign(np.linalg.det(u @ vt))])
    return float(np.trace(np.diag(singular) @ sign) / (a**2).sum())


def evaluate_uwb(
    name: str, path: Path, rec: Recording, bearings: list[BearingMeasurement]
) -> list[Row]:
    """Wi-Fi alone, UWB alone and both (each with odometry), with and without the range
    scale state: ATE median, similarity scale, update median against Wi-Fi alone."""
    ranges = [range_from_msg(m.msg) for m in read_messages(path, ["/uwb/range"])]
    # the recording's surveyed anchors and tag, as it gives them to uwb_node
    uwb = read_params_file(path / "params.yaml", "uwb_node")
    rec = dataclasses.replace(
        rec,
        config=dataclasses.replace(
            rec.config, anchors=list(uwb["anchors"]), tag_pose=list(uwb["tag_pose"])
        ),
    )
    variants: tuple[Variant, ...] = (
        ("Wi-Fi", bearings, (), {"use_uwb": False}),
        ("UWB", [], ranges, {}),
        ("Wi-Fi + UWB", bearings, ranges, {}),
        ("UWB, range scale", [], ranges, {"uwb_range_scale": True}),
        ("Wi-Fi + UWB, range scale", bearings, ranges, {"uwb_range_scale": True}),
    )
    print(f"\n{name}: {rec.duration_s:.0f} s, {len(bearings)} bearings, {len(ranges)} ranges")
    print(
        f"  {'with odometry':26s} {'ATE med':>8s} {'p90':>6s} {'scale':>7s} {'upd med':>8s}"
        f" {'/ Wi-Fi':>8s} {'p99':>7s}  range bias, scale"
    )
    out = {}
    for label, b, r, overrides in variants:
        config = dataclasses.replace(rec.config, **overrides)
        graph, realtime, _ = run(rec, b, config, r)
        errors = trajectory_errors(realtime, rec.truth)
        updates = np.array(graph.update_times_s) * 1e3
        out[label] = (errors, similarity_scale(realtime, rec.truth), float(np.median(updates)))
        errors, scale, median = out[label]
        biases = ", ".join(f"{v:+.3f}" for v in graph.range_biases().values()) or "-"
        print(
            f"  {label:26s} {errors['ate_median_m']:8.3f} {errors['ate_p90_m']:6.3f}"
            f" {scale:7.4f} {median:8.2f} {median / out['Wi-Fi'][2]:8.2f}"
            f" {np.percentile(updates, 99):7.2f}  {biases} m, {graph.range_scale():+.4f}"
        )
    rows = []
    for suffix in ("", ", range scale"):
        errors, scale, median = out[f"Wi-Fi + UWB{suffix}"]
        alone = min(out["Wi-Fi"][0]["ate_median_m"], out[f"UWB{suffix}"][0]["ate_median_m"])
        fused = errors["ate_median_m"] / alone
        rows += [
            _row(f"{name}{suffix}: ATE median, both (m)", errors["ate_median_m"], "-", None),
            _row(f"{name}{suffix}: both / best alone ATE median", fused, "< 1", fused < 1),
            _row(
                f"{name}{suffix}: |1 - similarity scale|",
                abs(1 - scale),
                "<= 0.005",
                abs(1 - scale) <= 0.005,
            ),
            _row(f"{name}{suffix}: update median (ms)", median, "<= 5", median <= 5),
            _row(
                f"{name}{suffix}: update median / Wi-Fi alone",
                median / out["Wi-Fi"][2],
                "-",
                None,
            ),
        ]
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.graph")
    parser.add_argument("--keep", type=Path, help="generate the recordings here (and keep them)")
    parser.add_argument("--outliers", type=float, default=0.2)
    parser.add_argument("--sigma-deg", type=float, default=5.0)
    args = parser.parse_args(argv)
    from wais_ros.tools.sim import simulate

    with tempfile.TemporaryDirectory() as tmpdir:
        root = args.keep or Path(tmpdir)
        rows = []
        for scenario, hard in (("office", True), ("corridor", False)):
            path = root / scenario
            if not (path / "metadata.yaml").exists():
                simulate(scenario, 1, path)
            rec = load(path)
            bearings = truth_bearings(rec, args.sigma_deg, args.outliers)
            rows += evaluate(scenario, rec, bearings, hard)
            if scenario == "office":
                first = dataclasses.replace(rec, odom=rec.odom[: len(rec.odom) // 3])
                for offset in (5.0, 10.0):
                    rows.append(ap_start_far_off(first, bearings, offset, Path(tmpdir)))
        path = root / "office-uwb"
        if not (path / "metadata.yaml").exists():
            simulate("office-uwb", 1, path)
        rec = load(path)
        bearings = truth_bearings(rec, args.sigma_deg, args.outliers)
        rows += evaluate_uwb("office-uwb", path, rec, bearings)
    print(f"\n{'figure':52s} {'value':>8s}  target")
    for name, value, target, status in rows:
        print(f"{name:52s} {value:8.3f}  {target:18s} {status}")
    return 1 if any(r[3] == "MISSED" for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
