"""libRSF's Labyrinth (CC BY-SA 4.0, ``data/librsf-labyrinth/SOURCE.md``) written as a recording
by hand, for the tests that need it without its wheel odometry or with parameters of their own."""

from pathlib import Path

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.messages import odometry_msg
from wais_ros.core.uwb import UWB_RANGE, uwb_range_msg
from wais_ros.tools.ingest_librsf import read_librsf

DATA = Path(__file__).parent / "data" / "librsf-labyrinth" / "Indoor_UWB_Input.txt"


def write_labyrinth(bag: Path, wheels: bool) -> tuple[list[str], list]:
    """Write the truth, the ranges and (``wheels``) the wheel odometry to ``bag``; return the
    anchors as the ``anchors`` parameter lists them, and the truth."""
    odometry, ranges, truth = read_librsf(DATA)
    kit = RosbagsKit()
    with BagWriter(bag) as writer:
        for g in truth:
            writer.write("/ground_truth", "nav_msgs/msg/Odometry", g.stamp_ns, odometry_msg(kit, g))
        for o in odometry if wheels else []:
            writer.write("/odom", "nav_msgs/msg/Odometry", o.stamp_ns, odometry_msg(kit, o))
        for r in ranges:
            writer.write("/uwb/range", UWB_RANGE, r.stamp_ns, uwb_range_msg(kit, r))
    anchors = sorted(
        {f"{r.anchor_id}={r.anchor_position[0]:g},{r.anchor_position[1]:g},0" for r in ranges}
    )
    return anchors, truth
