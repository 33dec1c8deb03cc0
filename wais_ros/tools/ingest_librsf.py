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

from pathlib import Path

import numpy as np
import yaml

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import quaternion_from_yaw
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg
from wais_ros.core.uwb import UWB_RANGE, UwbRangeMeasurement, uwb_range_msg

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


def _lines(path: Path, kind: str) -> list[list[float]]:
    rows = []
    try:
        text = path.read_text()
    except OSError as exc:
        raise WaisError(f"cannot read {path}: {exc}") from exc
    for number, line in enumerate(text.splitlines(), 1):
        fields = line.split()
        if not fields or fields[0] != kind:
            continue
        try:
            rows.append([float(v) for v in fields[1:]])
        except ValueError:
            raise WaisError(f"{path}:{number}: not a {kind} line of numbers") from None
    return rows


def ground_truth_path(source: Path) -> Path:
    """``X_Input.txt`` -> ``X_GT.txt`` (libRSF's naming)."""
    return source.with_name(source.name.replace("_Input", "_GT"))


def read_librsf(
    source: Path,
) -> tuple[list[OdometrySample], list[UwbRangeMeasurement], list[OdometrySample]]:
    """Odometry (integrated), ranges and ground truth of one dataset, in stamp order."""
    odom_rows = _lines(source, "odom2diff")
    range_rows = _lines(source, "range2")
    if not odom_rows or not range_rows:
        raise WaisError(f"{source}: no odom2diff and range2 lines (not a libRSF UWB dataset)")
    x = y = yaw = 0.0
    odometry = []
    previous = None
    for row in odom_rows:
        t, v_right, v_left, _, wheel_distance = row[:5]
        if previous is not None:
            dt = t - previous[0]
            v = 0.5 * (previous[1] + previous[2])
            w = (previous[2] - previous[1]) / (2.0 * previous[4])
            x += v * dt * np.cos(yaw + 0.5 * w * dt)
            y += v * dt * np.sin(yaw + 0.5 * w * dt)
            yaw += w * dt
        previous = (t, v_right, v_left, 0.0, wheel_distance)
        stamp = round(t * 1e9)
        odometry.append(OdometrySample(stamp, np.array([x, y, 0.0]), quaternion_from_yaw(yaw)))
    ranges = [
        UwbRangeMeasurement(
            stamp_ns=round(t * 1e9),
            anchor_id=f"A{int(anchor)}",
            tag_id="T0",
            range_m=distance,
            range_sigma_m=float(np.sqrt(variance)),
            anchor_position=np.array([ax, ay, 0.0]),
            frame_id="uwb_tag",
        )
        for t, distance, variance, ax, ay, anchor, *_ in range_rows
    ]
    gt_path = ground_truth_path(source)
    truth = [
        OdometrySample(
            round(row[0] * 1e9), np.array([row[1], row[2], 0.0]), np.array([0.0, 0.0, 0.0, 1.0])
        )
        for row in (_lines(gt_path, "point2") if gt_path.exists() else [])
    ]
    return odometry, ranges, truth


def ingest_librsf(
    source: str | Path, out: str | Path, storage: str = "mcap"
) -> tuple[dict[str, int], list[str]]:
    """Write the recording and its params file: the messages written per topic, and notes."""
    source = Path(source)
    odometry, ranges, truth = read_librsf(source)
    kit = RosbagsKit()
    events = [(o.stamp_ns, 0, "/odom", o) for o in odometry]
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
    (Path(out) / "params.yaml").write_text(
        head + yaml.safe_dump(params, sort_keys=False, default_flow_style=None)
    )
    notes = [] if truth else [f"no ground truth beside it ({ground_truth_path(source).name})"]
    return counts, notes
