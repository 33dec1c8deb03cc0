"""``wais demo``: the end-to-end demo on the simulated office (what ``make demo`` runs)."""

import argparse
from pathlib import Path

from wais_ros.tools.cli import Subparsers


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="simulate the office, run, evaluate; print the table, write plots"
    )
    p.add_argument("--out", default="demo-out", help="folder for everything (wiped first)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--bearing-window",
        type=float,
        default=180.0,
        metavar="S",
        help="seconds of CSI on which the bearing algorithms are compared",
    )
    p.add_argument(
        "--duration", type=float, metavar="S", help="shorten the office run to S seconds"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from wais_ros.tools.demo import demo

    return demo(Path(args.out), args.seed, args.bearing_window, args.duration)
