"""``wais launch --params YAML``: start the nodes with one params file, stop them cleanly."""

import argparse

from wais_ros.tools.cli import Subparsers
from wais_ros.tools.launcher import NODES, WIFI_NODES, launch


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "launch",
        help="start the nodes with one params file",
        description="Start csi_node, processing_node and wifi_graph_node (and uwb_node with "
        "--uwb). Arguments after '--' are extra --ros-args, each -p given to the nodes that "
        "declare it (e.g. -- -p use_sim_time:=true); a parameter of both csi_node and uwb_node "
        "(source, path, port, ...) names its node: -- -p uwb_node:port:=/dev/ttyACM1.",
    )
    p.add_argument("--params", required=True, help="ROS 2 params file for all nodes")
    p.add_argument("--nodes", nargs="+", choices=NODES, help="only these nodes")
    p.add_argument(
        "--uwb", action="store_true", help="uwb_node too (a DWM1001, a DecaRanging log or a bag)"
    )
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
    nodes = list(args.nodes or WIFI_NODES)
    if args.uwb and "uwb_node" not in nodes:
        nodes.append("uwb_node")
    return launch(args.params, nodes, args.composed, ros_args, args.resources)
