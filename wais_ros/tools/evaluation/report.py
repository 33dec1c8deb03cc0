"""``wais eval``: every figure of a run against the ground truth of its reference recording.

The run (``wais run`` output, or a live recording of the nodes' topics) is compared with the
reference's ``/ground_truth`` and ``/ground_truth/access_points``: the real-time estimate
(``/wais/odometry``), the smoothed keyframes (last ``/wais/path``), the batch optimum
(``/wais/batch/path``, written by ``wais run``), the input odometry alone, the AP map and the
bearings. Keys are flat, in metres and degrees, ``None`` where the run has no such output.
"""

import math
import operator
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wais_ros.core.bags.io import read_messages, topics_of
from wais_ros.core.config import read_params_file
from wais_ros.core.errors import WaisError
from wais_ros.core.measurements import AccessPointEstimate, BearingMeasurement, OdometrySample
from wais_ros.core.messages import (
    aps_from_map,
    bearing_from_msg,
    odometry_from_msg,
    poses_from_path,
)
from wais_ros.core.time import stamp_to_ns
from wais_ros.core.topics import Root
from wais_ros.core.uwb import UwbRangeMeasurement, range_from_msg
from wais_ros.tools.evaluation.trajectory import ap_errors, trajectory_errors
from wais_ros.tools.evaluation.uwb import (
    WallLine,
    graph_wall_errors,
    graph_wall_map,
    range_errors,
    uwb_ate,
    uwb_figures,
    uwb_truth,
    wall_errors,
    walls_from_msg,
)

INTERFACE_KEYS = (
    "ate_median_m",
    "ate_p90_m",
    "ate_rmse_m",
    "odom_ate_median_m",
    "orientation_median_deg",
    "bearing_median_deg",
    "bearing_p90_deg",
    "ap_error_median_m",
    "range_error_median_m",
)


@dataclass
class RunData:
    """What a run produced."""

    odometry: list[OdometrySample] = field(default_factory=list)
    path: list[OdometrySample] = field(default_factory=list)
    batch_path: list[OdometrySample] = field(default_factory=list)
    access_points: list[AccessPointEstimate] = field(default_factory=list)
    bearings: list[BearingMeasurement] = field(default_factory=list)
    uwb_ranges: list[UwbRangeMeasurement] = field(default_factory=list)
    uwb_poses: list[OdometrySample] = field(default_factory=list)
    uwb_smoothed_poses: list[OdometrySample] = field(default_factory=list)
    #: the last /uwb/walls of uwb_node, and of wifi_graph_node (use_uwb_walls)
    uwb_walls: list[WallLine] = field(default_factory=list)
    graph_walls: list[WallLine] = field(default_factory=list)


@dataclass
class ReferenceData:
    """The truth a simulated recording carries, and its input odometry."""

    ground_truth: list[OdometrySample] = field(default_factory=list)
    odometry: list[OdometrySample] = field(default_factory=list)
    access_points: list[AccessPointEstimate] = field(default_factory=list)
    radio_pose: list[float] = field(default_factory=lambda: [0.0] * 6)
    #: stamps of the CSI frames of each AP (for the share of windows that gave a bearing)
    frame_stamps: dict[bytes, np.ndarray] = field(default_factory=dict)
    #: the surveyed UWB anchors and the tag's mounting (uwb_node's anchors, tag_pose)
    anchors: dict[str, np.ndarray] = field(default_factory=dict)
    tag_pose: list[float] = field(default_factory=lambda: [0.0] * 6)
    walls: list[WallLine] = field(default_factory=list)


def _key(stamp: Any, txmac: Any) -> tuple[int, bytes]:
    return stamp_to_ns(stamp), bytes(bytearray(txmac))


def read_run(path: str | Path) -> RunData:
    """The outputs of a run (any of them may be missing)."""
    data = RunData()
    wanted = [Root.WAIS_ODOMETRY, Root.WAIS_PATH, Root.WAIS_BATCH_PATH, Root.ACCESS_POINTS]
    wanted += [Root.BEARING, Root.BEARING_QUALITY, Root.UWB_RANGE, Root.UWB_POSE, Root.UWB_WALLS]
    wanted += [Root.UWB_POSE_SMOOTHED]
    present = [t for t in wanted if t in topics_of(path)]
    if not present:
        raise WaisError(f"{path} has none of the outputs of a run ({', '.join(wanted)})")
    qualities, bearings = {}, []
    for m in read_messages(path, present):
        if m.topic == Root.WAIS_ODOMETRY:
            data.odometry.append(odometry_from_msg(m.msg))
        elif m.topic == Root.WAIS_PATH:
            data.path = poses_from_path(m.msg)
        elif m.topic == Root.WAIS_BATCH_PATH:
            data.batch_path = poses_from_path(m.msg)
        elif m.topic == Root.ACCESS_POINTS:
            data.access_points = aps_from_map(m.msg)
        elif m.topic == Root.BEARING_QUALITY:
            qualities[_key(m.msg.header.stamp, m.msg.txmac)] = m.msg
        elif m.topic == Root.UWB_RANGE:
            data.uwb_ranges.append(range_from_msg(m.msg))
        elif m.topic == Root.UWB_POSE:
            data.uwb_poses.append(odometry_from_msg(m.msg))
        elif m.topic == Root.UWB_POSE_SMOOTHED:
            data.uwb_smoothed_poses.append(odometry_from_msg(m.msg))
        elif m.topic == Root.UWB_WALLS and graph_wall_map(walls := walls_from_msg(m.msg)):
            data.graph_walls = walls
        elif m.topic == Root.UWB_WALLS:
            data.uwb_walls = walls_from_msg(m.msg)
        else:
            bearings.append(m.msg)
    for msg in bearings:
        try:
            data.bearings.append(
                bearing_from_msg(msg, qualities.get(_key(msg.header.stamp, msg.txmac)))
            )
        except ValueError:
            continue
    for topic, samples in (
        (Root.WAIS_ODOMETRY, data.odometry),
        (Root.WAIS_PATH, data.path),
        (Root.WAIS_BATCH_PATH, data.batch_path),
        (Root.UWB_POSE, data.uwb_poses),
        (Root.UWB_POSE_SMOOTHED, data.uwb_smoothed_poses),
    ):
        _check_poses(path, "run", topic, samples)
    return data


def read_reference(path: str | Path) -> ReferenceData:
    """The ground truth of a simulated recording (and the radio pose of its params file)."""
    data = ReferenceData()
    topics = topics_of(path)
    if Root.GROUND_TRUTH not in topics:
        raise WaisError(f"{path} has no {Root.GROUND_TRUTH}: it cannot serve as a reference")
    names: tuple[str, ...] = (
        Root.GROUND_TRUTH,
        Root.ODOM,
        Root.GROUND_TRUTH_ACCESS_POINTS,
        Root.CSI,
    )
    names += (Root.GROUND_TRUTH_WALLS,)
    frames: dict[bytes, list[int]] = {}
    for m in read_messages(path, [t for t in names if t in topics]):
        if m.topic == Root.CSI:
            frames.setdefault(bytes(bytearray(m.msg.txmac)), []).append(m.stamp_ns)
        elif m.topic == Root.GROUND_TRUTH:
            data.ground_truth.append(odometry_from_msg(m.msg))
        elif m.topic == Root.ODOM:
            data.odometry.append(odometry_from_msg(m.msg))
        elif m.topic == Root.GROUND_TRUTH_WALLS:
            data.walls = walls_from_msg(m.msg)
        else:
            data.access_points = aps_from_map(m.msg)
    data.frame_stamps = {mac: np.array(stamps) for mac, stamps in frames.items()}
    for topic, samples in ((Root.GROUND_TRUTH, data.ground_truth), (Root.ODOM, data.odometry)):
        _check_poses(path, "reference", topic, samples)
    params = Path(path) / "params.yaml"
    if params.exists():
        graph = read_params_file(params, "wifi_graph_node")
        data.radio_pose = list(graph.get("radio_pose", data.radio_pose))
    data.anchors, data.tag_pose = uwb_truth(params)
    return data


def _check_poses(path: str | Path, role: str, topic: str, samples: list[OdometrySample]) -> None:
    """WaisError naming the recording (the run or the reference) and what is wrong when some of
    its poses are none: positions or a quaternion not finite, or a quaternion of no length."""
    finite = np.isfinite
    faults = {  # (a NaN's norm is not < 1e-9: each pose has one fault of its quaternion)
        "NaN or infinite positions": [p for p in samples if not finite(p.position).all()],
        "a NaN or infinite quaternion": [p for p in samples if not finite(p.orientation).all()],
        "a zero quaternion": [p for p in samples if np.linalg.norm(p.orientation) < 1e-9],
    }
    said = [
        f"{len(b)} with {what} (the first at {b[0].stamp_ns} ns)" for what, b in faults.items() if b
    ]
    if said:
        use = "it cannot serve as a reference" if role == "reference" else "it cannot be evaluated"
        raise WaisError(
            f"{role} {path}: of its {len(samples)} {topic} poses, {', '.join(said)}: {use}"
        )


def _trajectory_errors(
    trajectory: list[OdometrySample],
    truth: list[OdometrySample],
    prefix: str,
    orientation_observed: bool,
) -> dict[str, float | None]:
    """Its figures; the orientation ones None when nothing observed it (ranges alone placed
    the robot: its yaw is whatever it started at, not an error anything could make smaller)."""
    try:
        figures: dict[str, float | None] = dict(trajectory_errors(trajectory, truth, prefix))
    except ValueError as exc:  # no overlap in time, or an empty ground truth
        name = prefix.rstrip("_") or "real-time"
        raise WaisError(
            f"the {name} trajectory cannot be compared with the ground truth: {exc}"
        ) from None
    if not orientation_observed:
        figures.update(dict.fromkeys([k for k in figures if "orientation_" in k]))
    return figures


def evaluate(
    run: RunData, reference: ReferenceData, hop_s: float = 0.5, range_only: bool = False
) -> dict[str, Any]:
    """All figures as one flat dict (docs/INTERFACE.md keys first); ``hop_s`` is the bearing hop;
    ``range_only``: the run placed the robot by UWB ranges alone, which observe no orientation
    (its orientation figures are None)."""
    from wais_ros.tools.evaluation.bearings import bearing_figures

    figures: dict[str, Any] = dict.fromkeys(INTERFACE_KEYS)
    truth = reference.ground_truth
    for prefix, trajectory, observed in (
        ("", run.odometry, not range_only),
        ("smoothed_", run.path, not range_only),
        ("batch_", run.batch_path, not range_only),
        ("odom_", reference.odometry, True),
    ):
        if trajectory:
            figures.update(_trajectory_errors(trajectory, truth, prefix, observed))
    if run.odometry and reference.odometry and figures["ate_median_m"]:
        figures["odom_over_ours_median"] = figures["odom_ate_median_m"] / figures["ate_median_m"]
    if run.odometry and run.batch_path and figures.get("batch_ate_median_m"):
        figures["ours_over_batch_median"] = figures["ate_median_m"] / figures["batch_ate_median_m"]
    if run.access_points and reference.access_points:
        figures.update(ap_errors(run.access_points, reference.access_points))
    if run.uwb_ranges:
        figures.update(
            uwb_figures(range_errors(run.uwb_ranges, truth, reference.anchors, reference.tag_pose))
        )
    if run.uwb_poses:
        figures.update(uwb_ate(run.uwb_poses, truth, reference.tag_pose))
    if run.uwb_smoothed_poses:
        figures.update(uwb_ate(run.uwb_smoothed_poses, truth, reference.tag_pose, "uwb_smoothed_"))
    if reference.walls and (run.uwb_walls or run.uwb_poses):
        figures.update(wall_errors(run.uwb_walls, reference.walls))
    if reference.walls and run.graph_walls:
        figures.update(graph_wall_errors(run.graph_walls, reference.walls))
    if run.bearings and reference.access_points:
        figures.update(
            bearing_figures(
                run.bearings,
                truth,
                reference.access_points,
                reference.radio_pose,
                reference.frame_stamps or None,
                hop_s,
            )
        )
    return figures


_REQUIREMENT = re.compile(r"^\s*([A-Za-z0-9_./-]+)\s*(<=|>=|==|<|>)\s*([-+0-9.eE]+)\s*$")
_OPERATORS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}
_OPERATORS["=="] = operator.eq


def parse_requirement(text: str) -> tuple[str, str, float]:
    """``("ate_median_m", "<=", 0.5)`` from ``"ate_median_m<=0.5"``; WaisError if malformed."""
    match = _REQUIREMENT.match(text)
    if not match:
        raise WaisError(f"requirement must look like KEY<=NUMBER (or >=, <, >, ==), got {text!r}")
    return match.group(1), match.group(2), float(match.group(3))


def failed_requirements(figures: dict[str, Any], requirements: list[str]) -> list[str]:
    """One line per requirement the figures do not meet (a missing figure fails too)."""
    failures = []
    for text in requirements:
        key, op, bound = parse_requirement(text)
        value = figures.get(key)
        if key not in figures:
            failures.append(f"{key}: no such figure")
        elif value is None or (isinstance(value, float) and math.isnan(value)):
            failures.append(f"{key}: the run has no such output (required {op} {bound:g})")
        elif not _OPERATORS[op](value, bound):
            failures.append(f"{key} = {value:.4g}, required {op} {bound:g}")
    return failures
