"""``wais run BAG --params YAML --out OUT``: the whole pipeline offline, deterministic."""

import argparse

from wais_ros.tools.cli import Subparsers


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="run bearings and the Wi-Fi graph over a recording",
        description="Read a recording (rosbag2 .mcap/.db3 or ROS 1 .bag), compute bearings from "
        "its /csi (or use its recorded bearings) and fuse them with /odom; write /bearing, "
        "/wais/odometry, /wais/path, /wais/access_points and /tf to OUT.",
    )
    p.add_argument("bag", help="input recording")
    p.add_argument("--params", help="ROS 2 params file (the same one the nodes take)")
    p.add_argument("--out", required=True, help="output recording to create")
    p.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--no-batch", action="store_true", help="skip the batch optimum (/wais/batch/path)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from wais_ros.tools.pipeline import run_pipeline

    summary = run_pipeline(
        args.bag, args.params, args.out, args.storage, not args.quiet, not args.no_batch
    )
    print(
        f"{summary.frames} CSI frames -> {summary.bearings} bearings; {summary.odometry} odometry "
        f"-> {summary.corrected} corrected poses; {summary.recording_s:.0f} s of recording in "
        f"{summary.wall_s:.1f} s ({summary.speedup:.0f}x real time); written to {args.out}"
    )
    if summary.uwb_ranges:
        print(f"{summary.uwb_ranges} UWB ranges -> /uwb/range")
    for room, counts in summary.counters.items():
        dropped = {k: v for k, v in counts.items() if k.startswith("dropped/")}
        if dropped:
            print(f"{room} dropped: " + ", ".join(f"{k[8:]}={v}" for k, v in dropped.items()))
    return 0
