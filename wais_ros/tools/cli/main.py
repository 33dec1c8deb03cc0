"""Entry point of ``wais``: collects the subcommands and turns user errors into one line."""

import argparse
import importlib
import logging
import sys

from wais_ros import __version__
from wais_ros.core.errors import WaisError

#: Subcommand modules under ``wais_ros.tools.cli``; each has ``register(subparsers)`` which sets
#: ``func(args) -> int`` on its parser.
SUBCOMMANDS: list[str] = [
    "sim",
    "replay",
    "record",
    "recover",
    "launch",
    "run",
    "eval",
    "demo",
    "ingest",
    "calibrate",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wais",
        description="Wi-Fi access points as SLAM landmarks: simulate, ingest, run, evaluate.",
    )
    parser.add_argument("--version", action="version", version=f"wais-ros {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"wais_ros.tools.cli.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 0 if args.command is None else 2
    # the algorithms' warnings (uncalibrated radio, dropped kinds of input), one line each
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except WaisError as exc:
        print(f"wais {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
