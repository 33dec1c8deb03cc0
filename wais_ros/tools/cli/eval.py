"""``wais eval OUT --reference BAG``: accuracy (and cost) of a run against the ground truth."""

import argparse
import json
import sys
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from wais_ros.core.errors import WaisError
from wais_ros.tools.cli import Subparsers
from wais_ros.tools.outputs import output_dir, write_output, write_text_output

if TYPE_CHECKING:
    from wais_ros.tools.evaluation.report import ReferenceData, RunData

#: The lines printed, in order: (key, label); the rest is in --json.
SHOWN = [
    ("ate_median_m", "ATE median, real time (m)"),
    ("ate_p90_m", "ATE p90, real time (m)"),
    ("ate_rmse_m", "ATE RMSE, real time (m)"),
    ("orientation_median_deg", "orientation median, real time (deg)"),
    ("smoothed_ate_median_m", "ATE median, smoothed keyframes (m)"),
    ("batch_ate_median_m", "ATE median, batch optimum (m)"),
    ("odom_ate_median_m", "ATE median, odometry alone (m)"),
    ("odom_ate_se2_median_m", "ATE median, odometry alone, SE(2)-aligned (m)"),
    ("ap_error_median_m", "AP position error median (m)"),
    ("bearing_median_deg", "bearing error median (deg)"),
    ("bearing_p90_deg", "bearing error p90 (deg)"),
    ("range_error_median_m", "UWB range error median (m)"),
    ("range_bias_median_m", "UWB range bias median (m)"),
    ("uwb_ate_median_m", "UWB tag track error median, horizontal (m)"),
    ("uwb_ate_rmse_m", "UWB tag track error RMSE, horizontal (m)"),
    ("uwb_smoothed_ate_median_m", "UWB tag track error median, fixed-lag smoothed (m)"),
    ("uwb_smoothed_ate_rmse_m", "UWB tag track error RMSE, fixed-lag smoothed (m)"),
    ("wall_error_median_m", "UWB wall offset error median (m)"),
    ("walls_found", "UWB true walls mapped"),
    ("graph_wall_error_median_m", "UWB wall offset error median, the graph's (m)"),
    ("graph_walls_found", "UWB true walls mapped by the graph"),
    ("speedup", "offline speed (x real time)"),
    ("total_cpu_mean_cores", "live CPU, all nodes (cores)"),
    ("total_rss_peak_mb", "live RSS, all nodes (MB)"),
]


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "eval",
        help="accuracy of a run against a recording's ground truth",
        description="Compare a run (wais run output, or a recording of the nodes' topics) with "
        "the ground truth of the reference recording. With --require, exit 1 naming every "
        "figure out of bounds: a CI gate for a robot's configuration.",
    )
    p.add_argument("run", help="the run's recording (wais run --out, or wais record)")
    p.add_argument("--reference", required=True, help="recording with /ground_truth")
    p.add_argument("--json", metavar="FILE", help="write every figure as one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write PNG plots into DIR")
    p.add_argument(
        "--scenario", metavar="NAME|YAML", help="draw this scenario's floor plan under the plots"
    )
    p.add_argument("--tum", metavar="DIR", help="write TUM trajectory files into DIR (for evo)")
    p.add_argument(
        "--resources",
        metavar="FILE",
        help="add the CPU/memory of a live run (wais launch --resources FILE)",
    )
    p.add_argument(
        "--require",
        nargs="+",
        default=[],
        metavar="KEY<=X",
        help="bounds on figures, e.g. ate_median_m<=0.5 bearing_median_deg<=5",
    )
    p.set_defaults(func=run)


def _format(value: object) -> str:
    if value is None:
        return "n/a"
    return f"{value:.3f}" if isinstance(value, float) else str(value)


def run(args: argparse.Namespace) -> int:
    from wais_ros.core.bags.io import recording_fingerprint
    from wais_ros.tools.evaluation.report import (
        evaluate,
        failed_requirements,
        parse_requirement,
        read_reference,
        read_run,
    )
    from wais_ros.tools.pipeline import read_summary
    from wais_ros.tools.resources import ResourceTrace

    for text in args.require:
        parse_requirement(text)  # malformed bounds fail before the work
    summary = read_summary(args.run)
    if summary is None or not summary.input_fingerprint:
        print(
            f"wais eval: warning: {args.run} does not name the recording it was made from (a "
            f"live recording?): that {args.reference} is the one cannot be checked",
            file=sys.stderr,
        )
    else:
        reference_print = recording_fingerprint(args.reference)
        if reference_print != summary.input_fingerprint:
            raise WaisError(
                f"{args.reference} is not the recording {args.run} was made from (fingerprint "
                f"{reference_print}, the run's input {summary.input_fingerprint}: another seed "
                "or scenario?); evaluate the run against the recording it read"
            )
    run_data, reference = read_run(args.run), read_reference(args.reference)
    figures = evaluate(
        run_data,
        reference,
        summary.hop_s if summary else 0.5,
        summary is not None and summary.range_only,
    )
    if summary is not None:
        figures["speedup"] = summary.speedup
        figures["bearing_cpu_ms_per_bearing"] = (
            1000.0 * summary.bearing_cpu_s / summary.bearings if summary.bearings else None
        )
    if args.resources:
        if not Path(args.resources).exists():
            raise WaisError(f"resources file not found: {args.resources}")
        try:
            trace = ResourceTrace.load(args.resources)
        except (OSError, ValueError, TypeError) as exc:
            raise WaisError(f"{args.resources} is not a resource trace: {exc}") from None
        figures.update(trace.figures())
    for key, label in SHOWN:
        if key in figures:
            print(f"{label:<50}{_format(figures[key]):>10}")
    if args.json:
        text = json.dumps(figures, indent=2, sort_keys=False) + "\n"
        write_text_output(args.json, text, "figures")
    if args.tum:
        _write_tum(Path(args.tum), run_data, reference)
    if args.plots:
        _write_plots(Path(args.plots), run_data, reference, args.scenario)
    failures = failed_requirements(figures, args.require)
    for line in failures:
        print(f"wais eval: requirement not met: {line}", file=sys.stderr)
    return 1 if failures else 0


def _write_tum(folder: Path, run_data: "RunData", reference: "ReferenceData") -> None:
    from wais_ros.tools.evaluation.tum import write_tum

    output_dir(folder, "TUM trajectories")
    for name, samples in (
        ("wais_odometry", run_data.odometry),
        ("wais_path", run_data.path),
        ("batch_path", run_data.batch_path),
        ("odom", reference.odometry),
        ("ground_truth", reference.ground_truth),
    ):
        if samples:
            write_output(folder / f"{name}.tum", partial(write_tum, samples=samples), "trajectory")
    print(f"TUM trajectories written to {folder}")


def _write_plots(
    folder: Path, run_data: "RunData", reference: "ReferenceData", scenario: str | None
) -> None:
    from wais_ros.tools.evaluation.bearings import bearing_errors_deg
    from wais_ros.tools.evaluation.plots import (
        plot_bearing_cdf,
        plot_error_over_time,
        plot_trajectories,
        scenario_walls,
    )

    output_dir(folder, "plots")
    walls = scenario_walls(scenario) if scenario else None
    plots = [
        (
            "trajectories.png",
            partial(plot_trajectories, run=run_data, reference=reference, walls=walls),
        ),
        ("error_over_time.png", partial(plot_error_over_time, run=run_data, reference=reference)),
    ]
    if run_data.bearings and reference.access_points:
        errors = bearing_errors_deg(
            run_data.bearings, reference.ground_truth, reference.access_points, reference.radio_pose
        )
        plots.append(
            ("bearing_cdf.png", partial(plot_bearing_cdf, errors_deg={"this run": errors}))
        )
    if run_data.uwb_poses:
        from wais_ros.tools.evaluation.uwb_plots import plot_uwb_track

        track = partial(
            plot_uwb_track,
            tracked=run_data.uwb_poses,
            truth=reference.ground_truth,
            tag_pose=reference.tag_pose,
            true_walls=reference.walls,
            mapped_walls=run_data.uwb_walls,
            anchors=reference.anchors,
        )
        plots.append(("uwb_track.png", track))
    for name, plot in plots:
        write_output(folder / name, plot, "plot")
    print(f"plots written to {folder}")
