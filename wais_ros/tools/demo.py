"""``make demo`` / ``wais demo``: the whole suite on the simulated ``office``, in one table.

Simulates ``office`` (uncalibrated radio, VIO odometry) and its ``calibration`` run, calibrates
the radio, runs the pipeline, evaluates it against the ground truth, compares the bearing
algorithms on the same CSI, prints every figure beside the WAIS paper's, and writes the plots;
then the UWB paper's anechoic chamber (``uwb-chamber``): our range beside the paper's, a CIR plot.
"""

import resource
import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from processing_node.config import ProcessingConfig
from wais_ros.core.config import load_config, write_params_with
from wais_ros.core.errors import WaisError
from wais_ros.tools.cli.main import main as wais
from wais_ros.tools.evaluation.bearings import bearing_errors_deg
from wais_ros.tools.evaluation.plots import (
    plot_bearing_cdf,
    plot_error_over_time,
    plot_trajectories,
    scenario_walls,
)
from wais_ros.tools.evaluation.report import evaluate, read_reference, read_run
from wais_ros.tools.pipeline import RunSummary, estimate_bearings, run_pipeline

#: Bearing algorithms compared on the same CSI: (label, algo, calibrated).
ALGORITHMS = [
    ("PCAB, calibrated", "pcab", True),
    ("PCAB, uncalibrated", "pcab", False),
    ("2D-FFT", "fft", True),
    ("MUSIC", "music", True),
    ("SpotFi", "spotfi", True),
]


#: a bearing algorithm's row: its label, its errors (deg), its CPU per bearing (ms)
BearingRow = tuple[str, np.ndarray, float | None]


def _step(text: str) -> float:
    print(f"\n== {text}", flush=True)
    return time.perf_counter()


def _call(argv: list[object]) -> None:
    status = wais([str(a) for a in argv])
    if status:
        raise WaisError(f"`wais {' '.join(map(str, argv))}` failed (exit {status})")


def _fmt(value: float | None, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def demo(
    out_dir: Path, seed: int = 1, bearing_window_s: float = 180.0, duration_s: float | None = None
) -> int:
    """Run the demo into ``out_dir`` (wiped first); print the table; return 0.

    ``duration_s`` shortens the office run (for a quick look; the figures need the full run).
    """
    start = time.perf_counter()
    shutil.rmtree(out_dir, ignore_errors=True)
    out_dir.mkdir(parents=True)
    office, calibration = out_dir / "office", out_dir / "calibration"
    compensation, run_dir, plots = out_dir / "compensation", out_dir / "run", out_dir / "plots"

    _step("1/5 simulating the office (22 min of VIO, 5 APs, uncalibrated radio)")
    shorter: list[object] = [] if duration_s is None else ["--duration", duration_s]
    _call(["sim", "--scenario", "office", "--seed", seed, "--out", office, *shorter])
    _step("2/5 simulating the calibration run and calibrating the radio")
    _call(["sim", "--scenario", "calibration", "--seed", seed, "--out", calibration])
    _call(
        ["calibrate", calibration, "--params", calibration / "params.yaml", "--out", compensation]
    )
    params = write_params_with(
        office / "params.yaml",
        out_dir / "params.yaml",
        "processing_node",
        compensation_dir=str(compensation.resolve()),  # a relative one is read from out_dir
    )

    _step("3/5 wais run: bearings + Wi-Fi graph over the whole recording")
    summary = run_pipeline(office, params, run_dir)
    run, reference = read_run(run_dir), read_reference(office)
    figures = evaluate(run, reference, summary.hop_s)

    _step(f"4/5 bearing algorithms on the same CSI (first {bearing_window_s:.0f} s)")
    calibrated = load_config(ProcessingConfig, params, "processing_node")
    errors: dict[str, np.ndarray] = {}
    bearing_rows: list[BearingRow] = []
    for label, algo, with_compensation in ALGORITHMS:
        config = replace(
            calibrated,
            algo=algo,
            compensation_dir=calibrated.compensation_dir if with_compensation else "",
        )
        bearings, cpu_s, _ = estimate_bearings(office, config, bearing_window_s)
        err = bearing_errors_deg(
            bearings, reference.ground_truth, reference.access_points, reference.radio_pose
        )
        err = err[np.isfinite(err)]  # bearings whose truth is unknown
        errors[label] = err
        ms = 1000.0 * cpu_s / len(bearings) if bearings else None
        bearing_rows.append((label, err, ms))
        print(f"   {label}: {len(bearings)} bearings", flush=True)

    _step("5/5 plots")
    plots.mkdir()
    plot_trajectories(plots / "trajectories.png", run, reference, scenario_walls("office"))
    plot_error_over_time(plots / "error_over_time.png", run, reference)
    plot_bearing_cdf(plots / "bearing_cdf.png", errors)

    peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    cores = (summary.bearing_cpu_s + summary.graph_cpu_s) / max(summary.recording_s, 1e-9)
    _print_table(figures, bearing_rows, summary, cores, peak_rss_mb)
    _uwb_chamber(out_dir, plots, seed)
    _uwb_room(out_dir, plots, seed)
    print(
        f"\nplots: {plots}/trajectories.png, error_over_time.png, bearing_cdf.png, uwb_cir.png, "
        "uwb_track.png"
    )
    print(f"demo finished in {time.perf_counter() - start:.0f} s; everything is in {out_dir}")
    return 0


def _uwb_chamber(out_dir: Path, plots: Path, seed: int) -> None:
    """UWB: the paper's anechoic chamber simulated, our CIR processing's range beside the
    paper's (Section IV-A), and one CIR plotted with the paths found in it."""
    from wais_ros.tools.evaluation.uwb import PAPER_CHAMBER, chamber_figures, chamber_rows
    from wais_ros.tools.evaluation.uwb_plots import plot_cir
    from wais_ros.tools.uwb_run import process_recording

    chamber = out_dir / "uwb-chamber"
    _call(["sim", "--scenario", "uwb-chamber", "--seed", seed, "--out", chamber])
    cirs = process_recording(chamber, chamber / "params.yaml").cirs
    plot_cir(plots / "uwb_cir.png", cirs[0], "uwb-chamber: the direct path and the metal panel")
    print(
        f"\nUWB CHAMBER (paper IV-A: anchor-tag {PAPER_CHAMBER['range_m']:.3f} m; "
        f"range = {PAPER_CHAMBER['panel_path_m']:.3f} m via the panel - excess)"
    )
    print(f"{'method':<40}{'TDoA':>11}{'excess (m)':>12}{'range (m)':>11}{'error (cm)':>12}")
    print("-" * 86)
    for method, tdoa, excess, estimate, error in chamber_rows(chamber_figures(cirs)):
        print(f"{method:<40}{tdoa:>11}{excess:>12}{estimate:>11}{error:>12}")


def _uwb_room(out_dir: Path, plots: Path, seed: int) -> None:
    """UWB: the paper's room (IV-B) simulated, the tag tracked and the walls mapped by
    uwb_node's back end, one line beside the paper's figures and the track plotted."""
    from wais_ros.core.bags.io import read_messages
    from wais_ros.core.messages import odometry_from_msg
    from wais_ros.tools.evaluation.uwb import uwb_ate, uwb_truth, wall_errors, walls_from_msg
    from wais_ros.tools.evaluation.uwb_plots import plot_uwb_track

    room = out_dir / "uwb-room"
    _call(["sim", "--scenario", "uwb-room", "--seed", seed, "--out", room])
    run = out_dir / "uwb-room-run"
    _call(["run", room, "--params", room / "params.yaml", "--out", run])
    tracked = [odometry_from_msg(m.msg) for m in read_messages(run, ["/uwb/pose"])]
    mapped = [walls_from_msg(m.msg) for m in read_messages(run, ["/uwb/walls"])][-1]
    truth = [odometry_from_msg(m.msg) for m in read_messages(room, ["/ground_truth"])]
    true_walls = walls_from_msg(next(iter(read_messages(room, ["/ground_truth/walls"]))).msg)
    anchors, tag_pose = uwb_truth(room / "params.yaml")
    ate = uwb_ate(tracked, truth, tag_pose)
    walls = wall_errors(mapped, true_walls)
    plot_uwb_track(plots / "uwb_track.png", tracked, truth, tag_pose, true_walls, mapped, anchors)
    print(
        f"\nUWB ROOM (paper IV-B): tag track median {_cm(ate['uwb_ate_median_m'])} cm "
        f"(paper < 15 cm); walls {walls['walls_found']}/{walls['walls_true']} mapped, median "
        f"{100 * (walls['wall_error_median_m'] or float('nan')):.1f} cm off (paper < 2 m)"
    )


def _cm(metres: float | None) -> str:
    return "n/a" if metres is None else f"{100 * metres:.1f}"


def _print_table(
    figures: dict[str, Any],
    bearing_rows: list[BearingRow],
    summary: RunSummary,
    cores: float,
    peak_rss_mb: float,
) -> None:
    f = figures.get
    rows = [
        ("TRAJECTORY (office, real time = /wais/odometry)", "", ""),
        (
            "odometry alone: ATE median / p90 (m)",
            f"{_fmt(f('odom_ate_median_m'))} / {_fmt(f('odom_ate_p90_m'))}",
            "4.41 (odometry only, Table 2)",
        ),
        (
            "ours, real time: ATE median / p90 (m)",
            f"{_fmt(f('ate_median_m'))} / {_fmt(f('ate_p90_m'))}",
            "0.85 / 1.85 (Wi-Fi+VIO)",
        ),
        (
            "ours, real time: orientation median (deg)",
            _fmt(f("orientation_median_deg"), 1),
            "3 (Wi-Fi+VIO); 2.6 overall",
        ),
        (
            "ours, smoothed: ATE median / p90 (m)",
            f"{_fmt(f('smoothed_ate_median_m'))} / {_fmt(f('smoothed_ate_p90_m'))}",
            "-",
        ),
        (
            "batch optimum: ATE median / p90 (m)",
            f"{_fmt(f('batch_ate_median_m'))} / {_fmt(f('batch_ate_p90_m'))}",
            "-",
        ),
        ("AP position error median (m)", _fmt(f("ap_error_median_m")), "-"),
        ("BEARINGS (median / p90 error, CPU per bearing)", "", ""),
    ]
    paper = {
        "PCAB, calibrated": "5.3 deg median",
        "PCAB, uncalibrated": "115 deg median",
        "2D-FFT": "1.43x PCAB error, ~50x CPU",
        "MUSIC": "-",
        "SpotFi": "1.8x PCAB error",
    }
    for label, err, ms in bearing_rows:
        if err.size:
            text = f"{np.median(err):.1f} / {np.percentile(err, 90):.1f} deg, {_fmt(ms, 3)} ms"
        else:
            text = "no bearings"
        rows.append((f"  {label}", text, paper[label]))
    rows += [
        ("COST", "", ""),
        ("offline speed (x real time)", f"{summary.speedup:.0f}x", "-"),
        ("CPU of bearings + graph per second of data (cores)", f"{cores:.3f}", "0.75"),
        ("peak memory of this whole demo process (MB)", f"{peak_rss_mb:.0f}", "720 (total)"),
    ]
    print()
    print(f"{'figure':<52}{'wais-ros':<30}{'WAIS paper'}")
    print("-" * 110)
    for label, ours, theirs in rows:
        print(f"{label:<52}{ours:<30}{theirs}")
