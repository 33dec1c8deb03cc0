"""``wais replay BAG``: publish a recording's topics on time, with /clock (like ros2 bag play)."""

import argparse

from wais_ros.tools.cli import Subparsers


def _remap(text: str) -> tuple[str, str]:
    source, sep, target = text.partition(":=")
    if not sep or not source or not target:
        raise argparse.ArgumentTypeError(f"remap must be FROM:=TO, got {text!r}")
    return source, target


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser("replay", help="publish a recording's topics on time, with /clock")
    p.add_argument("bag", help="rosbag2 recording (directory, .mcap or .db3)")
    p.add_argument("--rate", type=float, default=1.0, help="speed relative to recorded time")
    p.add_argument("--loop", action="store_true", help="start again at the end")
    p.add_argument("--start", type=float, default=0.0, metavar="S", help="skip the first S s")
    p.add_argument("--duration", type=float, metavar="S", help="play only S s (from --start)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    p.add_argument(
        "--remap", nargs="+", type=_remap, default=[], metavar="FROM:=TO", help="rename topics"
    )
    p.add_argument(
        "--clock", type=float, default=20.0, metavar="HZ", help="/clock rate (default 20; 0=off)"
    )
    p.add_argument(
        "--wait-for",
        nargs="+",
        default=[],
        metavar="TOPIC",
        help="start only once these topics have a subscriber",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from wais_ros.tools.ros.replay import ReplayOptions, replay

    options = ReplayOptions(
        rate=args.rate,
        loop=args.loop,
        start_s=args.start,
        duration_s=args.duration,
        topics=args.topics,
        remap=dict(args.remap),
        clock_hz=args.clock,
        wait_for=args.wait_for,
    )
    return replay(args.bag, options)
