"""``wais launch --params YAML``: start the three nodes with one params file, stop them cleanly."""

import argparse

from wais_ros.tools.launcher import NODES, launch


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "launch",
        help="start the nodes with one params file",
        description="Start csi_node, processing_node and wifi_graph_node. Arguments after "
        "'--' are passed to every node as extra --ros-args (e.g. -- -p use_sim_time:=true).",
    )
    p.add_argument("--params", required=True, help="ROS 2 params file for all nodes")
    p.add_argument("--nodes", nargs="+", choices=NODES, help="only these nodes")
    p.add_argument(
        "--composed", action="store_true", help="all nodes in one process on one executor"
    )
    p.add_argument(
        "--resources", metavar="FILE", help="sample each node's CPU and memory into FILE (JSON)"
    )
    p.add_argument("ros_args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    ros_args = args.ros_args[1:] if args.ros_args[:1] == ["--"] else args.ros_args
    return launch(args.params, args.nodes, args.composed, ros_args, args.resources)
