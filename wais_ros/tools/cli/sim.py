"""``wais sim``: write a simulated recording of a scenario (see ``wais_ros.tools.sim``)."""

import argparse

from wais_ros.core.bags.io import STORAGES
from wais_ros.core.errors import WaisError
from wais_ros.tools.cli import Subparsers
from wais_ros.tools.sim import list_scenarios, simulate


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "sim",
        help="simulate a recording: /csi, /odom, /ground_truth and BAG/params.yaml",
        description=(
            "Simulate a robot with a Wi-Fi radio driving through a building (a scenario file) "
            "and write what it would record, with the ground truth beside it."
        ),
    )
    parser.add_argument("--scenario", help="a shipped scenario name (see --list) or a YAML file")
    parser.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    parser.add_argument("--out", help="output recording (a rosbag2 directory; X.bag with --ros1)")
    parser.add_argument("--storage", choices=sorted(STORAGES), default="mcap")
    parser.add_argument("--ros1", action="store_true", help="write a WAIS-format ROS 1 .bag")
    parser.add_argument("--duration", type=float, help="record SECONDS (default: the scenario's)")
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.list:
        scenarios = list_scenarios()
        width = max(len(name) for name in scenarios)
        for name, description in scenarios.items():
            print(f"{name:<{width}}  {description}")
        return 0
    if not args.scenario or not args.out:
        raise WaisError("--scenario and --out are required (or --list)")
    summary = simulate(
        args.scenario,
        args.seed,
        args.out,
        storage=args.storage,
        ros1=args.ros1,
        duration_s=args.duration,
        progress=True,
    )
    print(
        f"wrote {summary.path} ({summary.bytes / 1e6:.1f} MB) in {summary.generation_s:.1f} s: "
        f"{summary.duration_s:.0f} s, {summary.distance_m:.0f} m driven, "
        f"odometry-only median error {summary.odometry_ate_median_m:.2f} m"
    )
    for mac, frames in summary.frames_per_ap.items():
        nlos = summary.nlos_fraction_per_ap[mac]
        print(f"  AP {mac}: {frames} frames, NLOS {100 * nlos:.0f}% of the time")
    if summary.uwb_ranges or summary.uwb_lost:
        print(f"  UWB: {summary.uwb_ranges} ranges, {summary.uwb_lost} exchanges lost")
    print(f"params: {summary.params_file}")
    return 0
