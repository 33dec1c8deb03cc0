"""Bearing benchmark on the simulated ``office``: PCAB, calibration and the baselines.

As the WAIS paper's Section 7.3: bearing error of PCAB uncalibrated, calibrated by
``wais calibrate`` on the ``calibration`` recording (same radio) and on the ideal radio of
``office-calibrated``; PCAB against 2D-FFT, MUSIC and SpotFi in accuracy and CPU per bearing,
all in this run on the same windows (the first ``SUBSET_S`` of office: the baselines are slow);
PCAB's throughput on one core. Each figure is printed beside the paper's and the target.

The measurements run in a child process with one BLAS thread: "one core", and OpenBLAS's
threads spin-waiting on the tiny matrices of PCAB cost more than they give (3x here).
"""

import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from wais_ros.core.bags.io import read_messages
from wais_ros.core.config import load_config, read_params_file
from wais_ros.core.measurements import AccessPointEstimate, BearingMeasurement, CsiFrame
from wais_ros.core.messages import aps_from_map, frame_from_wifi, odometry_from_msg
from wais_ros.core.trajectory import PoseTrajectory
from wais_ros.tools.cli.calibrate import calibrate_recording
from wais_ros.tools.evaluation.bearings import bearing_figures
from wais_ros.tools.sim import simulate

SEED = 1
SUBSET_S = 120.0
CHUNK = 256
ALGOS = ("pcab", "fft", "music", "spotfi")
TARGET_MEDIAN_DEG = 3.0
TARGET_P90_DEG = 10.0
TARGET_UNCALIBRATED_OVER_CALIBRATED = 3.0
TARGET_FFT_OVER_PCAB_ERROR = 1.2
TARGET_FFT_OVER_PCAB_CPU = 50.0
TARGET_PACKETS_PER_S = 20_000.0


@dataclass
class Recording:
    frames: list[CsiFrame]
    truth: PoseTrajectory
    aps: list[AccessPointEstimate]
    radio_pose: list[float]
    config: ProcessingConfig
    frame_stamps: dict[bytes, np.ndarray]


def _load(bag: Path) -> Recording:
    frames, poses, aps = [], [], {}
    for m in read_messages(bag, ["/csi", "/ground_truth", "/ground_truth/access_points"]):
        if m.topic == "/csi":
            frames.append(frame_from_wifi(m.msg))
        elif m.topic == "/ground_truth":
            poses.append(odometry_from_msg(m.msg))
        else:
            aps.update({ap.txmac: ap for ap in aps_from_map(m.msg)})
    params = bag / "params.yaml"
    stamps: dict[bytes, list[int]] = {}
    for f in frames:
        stamps.setdefault(f.txmac, []).append(f.stamp_ns)
    return Recording(
        frames,
        PoseTrajectory.from_samples(poses),
        list(aps.values()),
        list(read_params_file(params, "wifi_graph_node")["radio_pose"]),
        load_config(ProcessingConfig, params, "processing_node"),
        {mac: np.array(s) for mac, s in stamps.items()},
    )


def _estimate(
    config: ProcessingConfig, frames: list[CsiFrame]
) -> tuple[list[BearingMeasurement], float]:
    """Bearings and the CPU seconds they took (frames fed in chunks, as ``add_batch``)."""
    estimator = BearingEstimator(config)
    start = time.process_time()
    bearings: list[BearingMeasurement] = []
    for k in range(0, len(frames), CHUNK):
        bearings += estimator.add_batch(frames[k : k + CHUNK])
    return bearings, time.process_time() - start


def _figures(rec: Recording, config: ProcessingConfig, frames: list[CsiFrame]) -> dict[str, Any]:
    bearings, cpu = _estimate(config, frames)
    stamps = {m: s[s <= frames[-1].stamp_ns] for m, s in rec.frame_stamps.items()}
    fig = bearing_figures(bearings, rec.truth, rec.aps, rec.radio_pose, stamps, config.hop_s)
    fig["cpu_ms_per_bearing"] = 1e3 * cpu / max(len(bearings), 1)
    fig["packets_per_s"] = len(frames) / cpu
    return fig


def _mark(ok: bool) -> str:
    return "met" if ok else "MISSED"


ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def main() -> int:
    if any(os.environ.get(k) != v for k, v in ONE_THREAD.items()):
        child = [sys.executable, "-m", "bench.bearings"]
        return subprocess.run(child, env={**os.environ, **ONE_THREAD}, check=False).returncode
    failed = []
    with tempfile.TemporaryDirectory(prefix="wais-bench-bearings-") as tmp:
        folder = Path(tmp)
        for name in ("calibration", "office", "office-calibrated"):
            simulate(name, SEED, folder / name)
        cal = folder / "calibration"
        cal_config = load_config(ProcessingConfig, cal / "params.yaml", "processing_node")
        cal_pose = read_params_file(cal / "params.yaml", "wifi_graph_node")["radio_pose"]
        start = time.process_time()
        report = calibrate_recording(cal, cal_config, cal_pose, folder / "comp", log=lambda _: None)
        cal_cpu = time.process_time() - start
        office = _load(folder / "office")
        ideal = _load(folder / "office-calibrated")
        calibrated = replace(office.config, compensation_dir=str(folder / "comp"))

        print("Calibration (wais calibrate on 'calibration', the paper's Section 5.2):")
        for r in report.results:
            print(
                f"  {r.rx_id}-{r.chan}: {r.n_packets} packets; unexplained CSI power "
                f"{r.residual_raw:.3f} raw -> {r.residual_coarse:.3f} SVD -> "
                f"{r.residual_fine:.3f} LM; PCAB on the calibration run "
                f"{report.before_deg:.1f} -> {report.after_deg:.1f} deg; {cal_cpu:.1f} s CPU"
            )

        rows = {
            "uncalibrated": _figures(office, office.config, office.frames),
            "calibrated (wais calibrate)": _figures(office, calibrated, office.frames),
            "calibrated, every window": _figures(
                office, replace(calibrated, min_confidence=0.0), office.frames
            ),
            "ideal radio (office-calibrated)": _figures(ideal, ideal.config, ideal.frames),
        }
        print(f"\nPCAB on office ({len(office.frames)} frames, {len(office.aps)} APs), degrees:")
        print(f"  {'':34}{'median':>8}{'p90':>8}{'windows':>9}{'n':>7}")
        for name, fig in rows.items():
            print(
                f"  {name:34}{fig['bearing_median_deg']:8.2f}{fig['bearing_p90_deg']:8.2f}"
                f"{fig['bearing_window_fraction']:9.2f}{fig['bearing_n']:7d}"
            )
        cal_fig, raw_fig = rows["calibrated (wais calibrate)"], rows["uncalibrated"]
        ratio = raw_fig["bearing_median_deg"] / cal_fig["bearing_median_deg"]
        checks = [
            (
                "calibrated median (deg)",
                cal_fig["bearing_median_deg"],
                "paper 5.3",
                f"<= {TARGET_MEDIAN_DEG}",
                cal_fig["bearing_median_deg"] <= TARGET_MEDIAN_DEG,
            ),
            (
                "calibrated p90 (deg)",
                cal_fig["bearing_p90_deg"],
                "",
                f"<= {TARGET_P90_DEG}",
                cal_fig["bearing_p90_deg"] <= TARGET_P90_DEG,
            ),
            (
                "uncalibrated / calibrated median",
                ratio,
                "paper 115/5.3 = 21.7",
                f">= {TARGET_UNCALIBRATED_OVER_CALIBRATED}",
                ratio >= TARGET_UNCALIBRATED_OVER_CALIBRATED,
            ),
        ]

        t_end = office.frames[0].stamp_ns + round(SUBSET_S * 1e9)
        subset = [f for f in office.frames if f.stamp_ns < t_end]
        print(f"\nAlgorithms on the first {SUBSET_S:.0f} s of office ({len(subset)} frames):")
        print(f"  {'':8}{'uncalibrated':>16}{'calibrated (wais calibrate)':>36}")
        print(f"  {'algo':8}{'median':>8}{'p90':>8}{'median':>10}{'p90':>8}{'ms CPU/bearing':>16}")
        algos = {}
        for algo in ALGOS:
            raw = _figures(office, replace(office.config, algo=algo), subset)
            fixed = _figures(office, replace(calibrated, algo=algo), subset)
            algos[algo] = fixed
            print(
                f"  {algo:8}{raw['bearing_median_deg']:8.2f}{raw['bearing_p90_deg']:8.2f}"
                f"{fixed['bearing_median_deg']:10.2f}{fixed['bearing_p90_deg']:8.2f}"
                f"{fixed['cpu_ms_per_bearing']:16.3f}"
            )
        pcab = algos["pcab"]
        err = {a: algos[a]["bearing_median_deg"] / pcab["bearing_median_deg"] for a in ALGOS}
        cpu = algos["fft"]["cpu_ms_per_bearing"] / pcab["cpu_ms_per_bearing"]
        checks += [
            (
                "2D-FFT / PCAB median error",
                err["fft"],
                "paper 1.43",
                f">= {TARGET_FFT_OVER_PCAB_ERROR}",
                err["fft"] >= TARGET_FFT_OVER_PCAB_ERROR,
            ),
            (
                "2D-FFT / PCAB CPU per bearing",
                cpu,
                "paper ~51 (565%/11%)",
                f">= {TARGET_FFT_OVER_PCAB_CPU:.0f}",
                cpu >= TARGET_FFT_OVER_PCAB_CPU,
            ),
            ("MUSIC / PCAB median error", err["music"], "", "> 1", err["music"] > 1.0),
            ("SpotFi / PCAB median error", err["spotfi"], "paper 1.8", "> 1", err["spotfi"] > 1.0),
        ]

        best = 0.0
        for _ in range(3):  # the best of three: other processes share this machine
            _, seconds = _estimate(calibrated, office.frames)
            best = max(best, len(office.frames) / seconds)
        per_frame = BearingEstimator(calibrated)
        start = time.process_time()
        for f in subset:
            per_frame.add(f)
        one_by_one = len(subset) / (time.process_time() - start)
        print(f"\nPCAB throughput: add() one frame at a time {one_by_one:,.0f} packets/s")
        checks.append(
            (
                "PCAB packets/s, one core (add_batch)",
                best,
                "paper: 11% of a core at 20 Hz",
                f">= {TARGET_PACKETS_PER_S:,.0f}",
                best >= TARGET_PACKETS_PER_S,
            )
        )

    print(f"\n  {'figure':38}{'measured':>12}  {'paper':24}{'target':>10}")
    for name, value, paper, target, ok in checks:
        print(f"  {name:38}{value:12.2f}  {paper:24}{target:>10}  {_mark(ok)}")
        if not ok:
            failed.append(name)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
