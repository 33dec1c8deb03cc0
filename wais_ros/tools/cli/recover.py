"""``wais recover BAG``: complete a recording whose writer was killed or ran out of disk."""

import argparse

from wais_ros.tools.cli import Subparsers


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "recover",
        help="rewrite an unfinished mcap recording (writer killed, disk full) as a complete one",
        description="Read the messages of an mcap recording that has no footer or metadata.yaml "
        "up to its torn end and write them as a complete rosbag2 recording: in place, or to "
        "--out. The last second or so before the writer died (its open chunk) is lost.",
    )
    p.add_argument("bag", help="the unfinished recording (directory or .mcap file)")
    p.add_argument("--out", help="write the complete recording here and keep BAG as it is")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from wais_ros.core.bags.recover import recover

    target, counts = recover(args.bag, args.out)
    print(f"recovered {target}: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    return 0
