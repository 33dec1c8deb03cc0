"""``wais ingest --format librsf FILE``: libRSF's UWB datasets (the Labyrinth) -> rosbag2.

libRSF (TU Chemnitz; data CC BY-SA 4.0) writes one measurement a line: ``range2 t range var
anchor_x anchor_y anchor_id snr`` and ``odom2diff t v_right v_left v_y wheel_distance
cov...``; its ground truth, beside it as ``..._GT.txt``, ``point2 t x y ...``. Written:
``/odom`` (the wheel speeds integrated from the origin of ``odom``, each held until the next
line; the yaw rate is ``(v_left - v_right) / (2 * wheel_distance)``: the Labyrinth's
"distance between wheels" is the half-track, and its right/left turn the other way; so read,
the odometry alone fits the ground truth to 4 cm median after an SE(2) alignment, read as
labelled to 0.9 m), ``/uwb/range`` (anchor ``A<id>``, its std from the line's variance, the
anchor's position in the plane), ``/ground_truth`` (positions; the data has no heading: identity
orientation) and ``BAG/params.yaml`` with the anchors as uwb_node's and wifi_graph_node's
``anchors`` and the graph's settings for a robot this small (keyframes every 10 cm, the whole
graph).
"""

import math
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
#: the graph's parameters for the Labyrinth's robot (10 cm keyframes; where it starts in the
#: anchors' frame is unknown: a loose first pose)
GRAPH_PARAMS = {
    "keyframe_distance": 0.1,
    "keyframe_angle": 0.2,
    "keyframe_interval": 0.5,
    "bearing_delay": 0.3,
    "fixed_lag": 0.0,
    "initial_pose_sigma": [10.0, 10.0, 0.01, 0.01, 0.01, 3.0],
    "odom_sigma_per_m": [0.05, 0.05, 0.01, 0.005, 0.005, 0.2],
    "uwb_bias": "common",
    "uwb_bias_sigma": 0.5,
}


#: fields each kind of line needs (after its name)
_WIDTH = {"odom2diff": 5, "range2": 6, "point2": 3}


def _lines(path: Path, kind: str, checks: RowChecks) -> list[list[float]]:
    """The numbers of each ``kind`` line; a short one (a file cut off) is left out, counted."""
    rows = []
    for number, line in enumerate(read_text(path).splitlines(), 1):
        fields = line.split()
        if not fields or fields[0] != kind:
            continue
        try:
            row = [float(v) for v in fields[1:]]
        except ValueError:
            raise WaisError(f"{path}:{number}: not a {kind} line of numbers") from None
        if len(row) < _WIDTH[kind]:
            checks.drop(f"{kind}/short_line")
            continue
        rows.append(row)
    return rows


def ground_truth_path(source: Path) -> Path:
    """``X_Input.txt`` -> ``X_GT.txt`` (libRSF's naming)."""
    return source.with_name(source.name.replace("_Input", "_GT"))


def _odometry(rows: list[list[float]], checks: RowChecks) -> list[OdometrySample]:
    """The wheel speeds integrated from the origin of ``odom``, each held until the next line;
    a line with a bad stamp, speed or wheel distance is left out (counted)."""
    x = y = yaw = 0.0
    odometry = []
    previous = None
    for row in rows:
        t, v_right, v_left, _, wheel_distance = row[:5]
        stamp = checks.stamp(t * 1e9, "odom2diff")
        if stamp is None:
            continue
        if not (math.isfinite(v_right) and math.isfinite(v_left) and wheel_distance > 0.0):
            checks.drop("odom2diff/bad_value")  # NaN, or a wheel distance <= 0 (or NaN)
            continue
        if previous is not None:
            dt = t - previous[0]
            v = 0.5 * (previous[1] + previous[2])
            w = (previous[2] - previous[1]) / (2.0 * previous[4])
            x += v * dt * np.cos(yaw + 0.5 * w * dt)
            y += v * dt * np.sin(yaw + 0.5 * w * dt)
            yaw += w * dt
        previous = (t, v_right, v_left, 0.0, wheel_distance)
        odometry.append(OdometrySample(stamp, np.array([x, y, 0.0]), quaternion_from_yaw(yaw)))
    return odometry


def _ranges(rows: list[list[float]], checks: RowChecks) -> list[UwbRangeMeasurement]:
    """The ranges uwb_node would take (the others counted)."""
    ranges = []
    for t, distance, variance, ax, ay, anchor, *_ in rows:
        stamp = checks.stamp(t * 1e9, "range2")
        if stamp is None:
            continue
        if not (math.isfinite(anchor) and anchor == int(anchor) and 0 <= anchor < 2**31):
            checks.drop("range2/bad_anchor_id")
            continue
        measured = checks.range(
            UwbRangeMeasurement(
                stamp_ns=stamp,
                anchor_id=f"A{int(anchor)}",
                tag_id="T0",
                range_m=distance,
                range_sigma_m=math.sqrt(variance) if variance >= 0.0 else math.nan,
                anchor_position=np.array([ax, ay, 0.0]),
                frame_id="uwb_tag",
            )
        )
        if measured is not None:
            ranges.append(measured)
    return ranges


def _truth(path: Path, checks: RowChecks) -> list[OdometrySample]:
    """The ground truth's positions (identity orientation); bad rows left out (counted)."""
    truth = []
    for row in _lines(path, "point2", checks) if path.exists() else []:
        stamp = checks.stamp(row[0] * 1e9, "point2")
        if stamp is None:
            continue
        if not (math.isfinite(row[1]) and math.isfinite(row[2])):
            checks.drop("point2/bad_value")
            continue
        position = np.array([row[1], row[2], 0.0])
        truth.append(OdometrySample(stamp, position, np.array([0.0, 0.0, 0.0, 1.0])))
    return truth


def read_librsf(
    source: Path, checks: RowChecks | None = None
) -> tuple[list[OdometrySample], list[UwbRangeMeasurement], list[OdometrySample]]:
    """Odometry (integrated), ranges and ground truth of one dataset, in stamp order; the rows
    left out are counted in ``checks``."""
    checks = checks or RowChecks()
    odom_rows = _lines(source, "odom2diff", checks)
    range_rows = _lines(source, "range2", checks)
    if not odom_rows or not range_rows:
        raise WaisError(f"{source}: no odom2diff and range2 lines (not a libRSF UWB dataset)")
    odometry, ranges = _odometry(odom_rows, checks), _ranges(range_rows, checks)
    if not odometry or not ranges:
        raise WaisError(
            f"{source}: no sound odom2diff and range2 lines ({checks.counters.summary()})"
        )
    return odometry, ranges, _truth(ground_truth_path(source), checks)


def ingest_librsf(
    source: str | Path, out: str | Path, storage: str = "mcap"
) -> tuple[dict[str, int], list[str]]:
    """Write the recording and its params file: the messages written per topic, and notes."""
    source = Path(source)
    checks = RowChecks()
    odometry, ranges, truth = read_librsf(source, checks)
    kit = RosbagsKit()
    events: list[tuple[int, int, str, Any]] = [(o.stamp_ns, 0, "/odom", o) for o in odometry]
    events += [(g.stamp_ns, 1, "/ground_truth", g) for g in truth]
    events += [(r.stamp_ns, 2, "/uwb/range", r) for r in ranges]
    events.sort(key=lambda e: e[:2])
    with BagWriter(out, storage=storage) as writer:
        for stamp, _, topic, item in events:
            if topic == "/uwb/range":
                writer.write(topic, UWB_RANGE, stamp, uwb_range_msg(kit, item))
            else:
                writer.write(topic, ODOMETRY, stamp, odometry_msg(kit, item))
        counts = dict(writer.counts)
    positions = {r.anchor_id: r.anchor_position for r in ranges}
    anchors = [f"{a}={p[0]:g},{p[1]:g},{p[2]:g}" for a, p in sorted(positions.items())]
    params = {
        "uwb_node": {"ros__parameters": {"anchors": anchors}},
        "wifi_graph_node": {"ros__parameters": {"anchors": list(anchors), **GRAPH_PARAMS}},
    }
    head = f"# Parameters for the libRSF dataset {source.name} (wais ingest --format librsf).\n"
    write_params_output(Path(out), Path(out) / "params.yaml", head, params)
    notes = [] if truth else [f"no ground truth beside it ({ground_truth_path(source).name})"]
    return counts, notes + checks.notes()
