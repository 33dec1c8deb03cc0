"""``wais record OUT --topics ...``: record live topics to mcap, losslessly (ros2 bag record)."""

import argparse

from wais_ros.tools.cli import Subparsers


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser("record", help="record live topics to a rosbag2 recording")
    p.add_argument("out", help="recording to create (a directory)")
    p.add_argument("--topics", nargs="+", required=True, metavar="TOPIC")
    p.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--idle", type=float, metavar="S", help="stop after S s without a message")
    p.add_argument("--use-sim-time", action="store_true", help="stamp messages with /clock time")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from wais_ros.tools.ros.record import record

    def log(line: str) -> None:
        print(line, flush=True)  # a supervising script waits for "subscribed to ..."

    return record(
        args.out, args.topics, args.storage, args.duration, args.use_sim_time, log, args.idle
    )
