"""``wais ingest --format hanyang DIR``: the Hanyang outdoor UWB dataset (2024) -> rosbag2.

A ``dynamic/..._Case_N`` folder of github cucudasluv/UWB-dataset (Apache-2.0): ``A<id>.csv``
per anchor (``%time`` ns, anchor id, anchor x, y, z, ``distanceFromTag`` m, RSSI), a DW1000
range from each of 4 anchors at ~10 Hz; ``trajectory.csv`` the RTK ground truth (ns, x, y, z,
heading in degrees) in the anchors' local frame. Written: ``/uwb/range`` (anchor ``A<id>``,
tag ``T0``, the anchor's surveyed position from its file), ``/ground_truth`` (``base_link`` in
``map``: the RTK antenna, z as measured) and ``BAG/params.yaml`` with the anchors as uwb_node's
and wifi_graph_node's ``anchors`` and the tag ``TAG_HEIGHT_M`` above ``base_link`` as their
``tag_pose`` (the dataset's static runs hold the tag 1.0 m up; its RTK z only varies by the
ground's slope).
"""

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import quaternion_from_yaw
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg
from wais_ros.core.uwb import UWB_RANGE, UwbRangeMeasurement, uwb_range_msg
from wais_ros.tools.ingest_rows import RowChecks, read_text
from wais_ros.tools.outputs import write_params_output

ODOMETRY = "nav_msgs/msg/Odometry"
#: the tag above the ground truth's point (the static runs: tag at 100 cm)
TAG_HEIGHT_M = 1.0
#: the authors' RMSE (RMSD_results.txt) of Trajectory A, case 1: (LS, ESKF) 2D, metres
AUTHORS_RMSE_2D = {"LOS": (1.038, 1.116), "NLOS": (0.978, 0.938)}


@dataclass
class HanyangData:
    """One dynamic case: the ranges in stamp order, the ground truth, the anchors."""

    ranges: list[UwbRangeMeasurement]
    truth: list[OdometrySample]
    anchors: dict[str, np.ndarray]
    #: what the ingest says of the rows left out
    notes: list[str] = field(default_factory=list)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan  # as numpy reads a field that is no number: that row is left out


def _csv(path: Path, columns: int, checks: RowChecks) -> np.ndarray:
    """The first ``columns`` of each row of a CSV with a header line; a row shorter than the
    header (the end of a file cut off) is left out and counted."""
    lines = read_text(path).splitlines()
    width = max(columns, len(lines[0].split(","))) if lines else columns
    rows = []
    for line in lines[1:]:
        fields = line.split(",")
        if not line.strip():
            continue
        if len(fields) < width:
            checks.drop(f"{path.name}/short_line")
            continue
        rows.append([_number(v) for v in fields[:columns]])
    return np.array(rows, dtype=np.float64).reshape(len(rows), columns)


def _finite(table: np.ndarray, path: Path, checks: RowChecks) -> np.ndarray:
    """The rows without a NaN or infinity (the others counted)."""
    keep = np.all(np.isfinite(table), axis=1)
    if not keep.all():
        checks.drop(f"{path.name}/not_finite", int(np.count_nonzero(~keep)))
    return table[keep]


def read_hanyang(folder: str | Path, checks: RowChecks | None = None) -> HanyangData:
    """The ranges, ground truth and anchors of one case folder; the rows left out (not
    finite, cut short, a bad stamp or range) are counted in ``checks``."""
    folder, checks = Path(folder), checks or RowChecks()
    files = sorted(folder.glob("A*.csv"))
    if not files or not (folder / "trajectory.csv").exists():
        raise WaisError(f"{folder}: no A<id>.csv and trajectory.csv (a hanyang dynamic case)")
    ranges, anchors = [], {}
    for path in files:
        table = _finite(_csv(path, 7, checks), path, checks)
        if len(table) == 0:
            continue
        number = table[0, 2]
        if not (number == int(number) and 0 <= number < 2**31):
            raise WaisError(f"{path}: anchor id {number:g} is not an anchor's number")
        anchor = f"A{int(number)}"
        anchors[anchor] = table[0, 3:6].copy()
        for row in table:
            stamp = checks.stamp(row[0], "range")
            if stamp is None:
                continue
            measured = checks.range(
                UwbRangeMeasurement(
                    stamp_ns=stamp,
                    anchor_id=anchor,
                    tag_id="T0",
                    range_m=float(row[6]),
                    anchor_position=row[3:6].copy(),
                    frame_id="uwb_tag",
                )
            )
            if measured is not None:
                ranges.append(measured)
    if not ranges:
        raise WaisError(f"{folder}: no range in its A<id>.csv ({checks.counters.summary()})")
    ranges.sort(key=lambda r: r.stamp_ns)
    gt = _finite(_csv(folder / "trajectory.csv", 5, checks), folder / "trajectory.csv", checks)
    truth = []
    for t, x, y, z, h in gt:
        stamp = checks.stamp(t, "trajectory")
        if stamp is not None:
            orientation = quaternion_from_yaw(float(np.radians(h)))
            truth.append(OdometrySample(stamp, np.array([x, y, z]), orientation, frame_id="map"))
    notes = [] if truth else ["trajectory.csv holds no ground truth"]
    return HanyangData(ranges, truth, anchors, notes + checks.notes())


def anchor_parameter(anchors: dict[str, np.ndarray]) -> list[str]:
    """uwb_node's ``anchors``: ``"ID=x,y,z"`` each."""
    return [f"{a}=" + ",".join(f"{v:g}" for v in p) for a, p in sorted(anchors.items())]


def ingest_hanyang(
    folder: str | Path, out: str | Path, storage: str = "mcap"
) -> tuple[dict[str, int], HanyangData]:
    """Write the recording and its params file: the messages written per topic, the data and
    the ingest's notes (rows left out)."""
    data = read_hanyang(folder)
    kit = RosbagsKit()
    events: list[tuple[int, int, str, Any]] = [
        (g.stamp_ns, 0, "/ground_truth", g) for g in data.truth
    ]
    events += [(r.stamp_ns, 1, "/uwb/range", r) for r in data.ranges]
    events.sort(key=lambda e: e[:2])
    with BagWriter(out, storage=storage) as writer:
        for stamp, _, topic, item in events:
            if topic == "/uwb/range":
                writer.write(topic, UWB_RANGE, stamp, uwb_range_msg(kit, item))
            else:
                writer.write(topic, ODOMETRY, stamp, odometry_msg(kit, item))
        counts = dict(writer.counts)
    tag_pose = [0.0, 0.0, TAG_HEIGHT_M, 0.0, 0.0, 0.0]
    # the survey (the anchors, the tag's mounting) for both nodes that fuse the ranges, as
    # wais sim gives it
    survey = {"anchors": anchor_parameter(data.anchors), "tag_pose": tag_pose}
    params = {
        "uwb_node": {"ros__parameters": dict(survey)},
        "wifi_graph_node": {"ros__parameters": dict(survey)},
    }
    head = (
        f"# Parameters for the Hanyang UWB case {Path(folder).name} (wais ingest --format "
        "hanyang).\n# The anchors' surveyed positions; the tag 1.0 m above the RTK point.\n"
    )
    write_params_output(Path(out), Path(out) / "params.yaml", head, params)
    return counts, data
