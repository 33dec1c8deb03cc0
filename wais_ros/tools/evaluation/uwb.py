"""UWB figures: each range against the true anchor-tag distance at its stamp; the chamber; the
tracked tag against its true position; the mapped walls against the true ones.

The truth is the reference's: ``/ground_truth`` (``base_link`` in ``map``), the tag's mounting
(uwb_node's ``tag_pose``) and the surveyed anchors (uwb_node's ``anchors``) of the reference's
params file, never the run's own anchor positions.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from uwb_node.cir import C, CirConfig, analyse_cir
from wais_ros.core.config import read_params_file
from wais_ros.core.geometry import pose_from_xyzrpy
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.trajectory import PoseTrajectory
from wais_ros.core.uwb import UwbCirSample, UwbRangeMeasurement, parse_anchors
from wais_ros.core.walls import GRAPH_WALL_PREFIX, MappedWall

if TYPE_CHECKING:
    from wais_ros.tools.sim.scenario import Scenario

#: The UWB paper, Section IV-A: the measured geometry and what it read from its CIR
PAPER_CHAMBER = {
    "range_m": 7.010,
    "panel_path_m": 4.699 + 4.547,
    "tdoa_ns": 754.0 - 747.0,
    "excess_m": 2.09,
    "estimate_m": 7.156,
    "error_m": 7.156 - 7.010,
}


def uwb_truth(params: Path) -> tuple[dict[str, np.ndarray], list[float]]:
    """The anchors and the tag pose a recording's params file gives uwb_node (empty if none)."""
    if not params.exists():
        return {}, [0.0] * 6
    uwb = read_params_file(params, "uwb_node")
    return parse_anchors(list(uwb.get("anchors", []))), list(uwb.get("tag_pose", [0.0] * 6))


def tag_positions(
    truth: Sequence[OdometrySample], stamps_ns: np.ndarray, tag_pose: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """``(positions (K, 3), covered (N,))``: the tag in ``map`` at the stamps ground truth
    covers (``positions`` rows follow the covered stamps in their given order)."""
    trajectory = PoseTrajectory.from_samples(truth)
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    covered = trajectory.covers(stamps)
    unique, inverse = np.unique(stamps[covered], return_inverse=True)
    if unique.size == 0:
        return np.zeros((0, 3)), covered
    poses = trajectory.at(unique).matrices() @ pose_from_xyzrpy(list(tag_pose))
    return poses[inverse, :3, 3], covered


def range_errors(
    ranges: Sequence[UwbRangeMeasurement],
    truth: Sequence[OdometrySample],
    anchors: dict[str, np.ndarray],
    tag_pose: Sequence[float],
) -> np.ndarray:
    """``range - true distance`` (m) of each range whose anchor is surveyed and whose stamp
    ground truth covers."""
    known = [r for r in ranges if r.anchor_id in anchors]
    if not known or not truth:
        return np.zeros(0)
    positions, covered = tag_positions(truth, np.array([r.stamp_ns for r in known]), tag_pose)
    kept = [r for r, c in zip(known, covered, strict=True) if c]
    anchor_xyz = np.array([anchors[r.anchor_id] for r in kept]).reshape(-1, 3)
    distance = np.linalg.norm(anchor_xyz - positions, axis=1)
    errors: np.ndarray = np.array([r.range_m for r in kept]) - distance
    return errors


def uwb_figures(errors: np.ndarray) -> dict[str, float | None]:
    """``range_error_median_m`` (of the absolute errors) and the signed median (the bias)."""
    if errors.size == 0:
        return {"range_error_median_m": None, "range_bias_median_m": None}
    return {
        "range_error_median_m": float(np.median(np.abs(errors))),
        "range_bias_median_m": float(np.median(errors)),
        "range_error_p90_m": float(np.percentile(np.abs(errors), 90)),
    }


@dataclass
class ChamberFigures:
    """The UWB paper's chamber experiment (IV-A) read from CIRs, ours beside the paper's way."""

    cirs: int
    #: the panel reflection's excess (TDoA x c) from CIR processing, median over CIRs, m
    excess_m: float
    #: range = (anchor-panel + panel-tag) - excess, m
    estimate_m: float
    error_m: float
    #: the paper's reading: the two highest peaks in whole taps (it read 747 and 754 ns)
    whole_taps: int
    whole_tap_estimate_m: float


def chamber_figures(
    cirs: Sequence[UwbCirSample],
    reflector_path_m: float = PAPER_CHAMBER["panel_path_m"],
    true_range_m: float = PAPER_CHAMBER["range_m"],
    config: CirConfig | None = None,
) -> ChamberFigures:
    """Range from the panel's reflection as the paper computes it, with our CIR processing's
    sub-tap excess and with the paper's whole-tap peak reading."""
    config = config or CirConfig()
    excess, taps = [], []
    for sample in cirs:
        paths = analyse_cir(sample.cir, sample.sample_period_s, config)
        if paths is not None and paths.reflection_excess_m.size:
            strongest = int(np.argmax(paths.reflection_power_db))
            excess.append(paths.reflection_excess_m[strongest])
        magnitude = np.abs(sample.cir)
        first = int(np.argmax(magnitude))
        masked = magnitude.copy()
        masked[max(first - 3, 0) : first + 4] = 0.0  # the second-highest peak: another path
        taps.append(abs(int(np.argmax(masked)) - first))
    if not excess:
        raise ValueError("no CIR shows a reflection")
    median = float(np.median(excess))
    whole = int(np.median(taps))
    tap_m = float(np.median([c.sample_period_s for c in cirs])) * C
    estimate = reflector_path_m - median
    return ChamberFigures(
        cirs=len(cirs),
        excess_m=median,
        estimate_m=estimate,
        error_m=estimate - true_range_m,
        whole_taps=whole,
        whole_tap_estimate_m=reflector_path_m - whole * tap_m,
    )


def reflection_detection(
    ranges: Sequence[UwbRangeMeasurement],
    truth: Sequence[OdometrySample],
    scenario: "Scenario",
    config: CirConfig | None = None,
    margin_db: float = 6.0,
    resolution_taps: float = 3.0,
) -> dict[str, float | int | None]:
    """How many first-order wall reflections CIR processing found, of those it could find.

    A reflection counts when the simulator's geometry puts it ``margin_db`` above the noise
    floor CIR processing detects at (``threshold_sigma`` noise RMS), ``margin_db`` above its
    weakest reflection (``min_reflection_db`` under the first path), and ``resolution_taps``
    from every other path (closer pulses merge into one). Found: a reported reflection within
    0.10 m of its true excess. Returns the rate, the count and the median excess error.
    """
    from wais_ros.tools.sim.floorplan import FloorPlan
    from wais_ros.tools.sim.uwb import SAMPLE_PERIOD_S, path_snr_db, uwb_paths
    from wais_ros.tools.sim.uwb_link import uwb_plan

    config = config or CirConfig()
    spec = scenario.uwb
    if spec is None:
        raise ValueError(f"scenario {scenario.name} has no UWB")
    anchors = {a.id: np.array(a.position) for a in spec.anchors}
    kept = [r for r in ranges if r.anchor_id in anchors]
    positions, covered = tag_positions(truth, np.array([r.stamp_ns for r in kept]), spec.tag.pose)
    kept = [r for r, c in zip(kept, covered, strict=True) if c]
    materials = [w.material for w in scenario.walls]
    plan = uwb_plan(spec, FloorPlan.from_walls(scenario.walls, scenario.materials), materials)
    delay = np.array([spec.materials[m].excess_delay_m for m in materials], dtype=np.float64)
    floor_db = 20.0 * np.log10(config.threshold_sigma)
    min_separation = resolution_taps * SAMPLE_PERIOD_S * C
    eligible, errors = 0, []
    for r, tag in zip(kept, positions, strict=True):
        paths = uwb_paths(anchors[r.anchor_id], tag[None], plan, delay, spec.radio)
        snr = path_snr_db(paths.gain_db, spec.radio)
        direct = int(np.flatnonzero(paths.wall < 0)[0])
        for v in np.flatnonzero(paths.wall >= 0):
            gap = np.min(np.abs(np.delete(paths.length_m, v) - paths.length_m[v]))
            relative = snr[v] - snr[direct]
            excess = paths.length_m[v] - paths.length_m[direct]
            if (
                snr[v] < floor_db + margin_db
                or relative < config.min_reflection_db + margin_db
                or gap < min_separation
                or excess > config.max_excess_m
            ):
                continue
            eligible += 1
            found = np.asarray(r.reflection_excess_m)
            errors.append(float(np.min(np.abs(found - excess))) if found.size else np.inf)
    errors_arr = np.array(errors)
    hits = errors_arr <= 0.10
    median = float(np.median(errors_arr[hits])) if hits.any() else None
    return {
        "reflections_eligible": eligible,
        "reflection_found_rate": float(hits.mean()) if eligible else None,
        "reflection_excess_error_median_m": median,
    }


def chamber_rows(ours: ChamberFigures) -> list[tuple[str, str, str, str, str]]:
    """The chamber table: (method, TDoA, excess m, range m, error cm), the paper's row first."""
    paper = PAPER_CHAMBER
    tap_m = C / (2 * 499.2e6)
    whole_excess = paper["panel_path_m"] - ours.whole_tap_estimate_m
    return [
        (
            "paper (peaks in whole ns, 2.99e8 m/s)",
            f"{paper['tdoa_ns']:.0f} ns",
            f"{paper['excess_m']:.3f}",
            f"{paper['estimate_m']:.3f}",
            f"{100 * paper['error_m']:+.1f}",
        ),
        (
            "ours, the paper's whole-tap reading",
            f"{ours.whole_taps} taps",
            f"{whole_excess:.3f}",
            f"{ours.whole_tap_estimate_m:.3f}",
            f"{100 * (ours.whole_tap_estimate_m - paper['range_m']):+.1f}",
        ),
        (
            "ours, CIR processing (sub-tap)",
            f"{ours.excess_m / tap_m:.2f} taps",
            f"{ours.excess_m:.3f}",
            f"{ours.estimate_m:.3f}",
            f"{100 * ours.error_m:+.1f}",
        ),
    ]


@dataclass
class WallLine:
    """A wall read from ``rf_msgs/WallMap``: its line and its extent."""

    id: str
    a: float
    b: float
    c: float
    start: np.ndarray  # (2,)
    end: np.ndarray  # (2,)


def walls_from_msg(msg: Any) -> list[WallLine]:
    """The walls of a ``rf_msgs/WallMap``."""
    return [
        WallLine(
            str(w.id),
            float(w.a),
            float(w.b),
            float(w.c),
            np.array([w.start.x, w.start.y]),
            np.array([w.end.x, w.end.y]),
        )
        for w in msg.walls
    ]


def uwb_ate(
    poses: Sequence[OdometrySample],
    truth: Sequence[OdometrySample],
    tag_pose: Sequence[float],
    prefix: str = "uwb_",
) -> dict[str, float | None]:
    """``uwb_ate_median_m`` / ``_rmse_m`` / ``_p90_m``: the tracked tag (``/uwb/pose``) against
    the tag's true position at each stamp, horizontal; ``prefix`` names another track's
    figures (``uwb_smoothed_``: ``/uwb/pose_smoothed``)."""
    none: dict[str, float | None] = {f"{prefix}ate_median_m": None, f"{prefix}ate_rmse_m": None}
    if not poses or not truth:
        return none
    stamps = np.array([p.stamp_ns for p in poses])
    positions, covered = tag_positions(truth, stamps, tag_pose)
    if not covered.any():
        return none
    tracked = np.array([p.position for p in poses])[covered, :2]
    error = np.linalg.norm(tracked - positions[:, :2], axis=1)
    return {
        f"{prefix}ate_median_m": float(np.median(error)),
        f"{prefix}ate_rmse_m": float(np.sqrt(np.mean(error**2))),
        f"{prefix}ate_p90_m": float(np.percentile(error, 90)),
    }


#: an estimated wall is a true wall's candidate when their lines are within this angle
WALL_ANGLE_TOLERANCE_DEG = 15.0


def wall_errors(
    mapped: Sequence[WallLine | MappedWall], true: Sequence[WallLine]
) -> dict[str, float | int | None]:
    """``wall_error_median_m``: for each true wall, the offset along its normal from its
    midpoint to the nearest mapped line no more than 15 deg off (facing either way);
    ``walls_found`` counts the true walls that have one, ``walls_mapped`` the mapped lines."""
    errors = []
    for t in true:
        mid = 0.5 * (t.start + t.end)
        normal = np.array([t.a, t.b]) / np.hypot(t.a, t.b)
        best = np.inf
        for m in mapped:
            n = np.array([m.a, m.b]) / np.hypot(m.a, m.b)
            if abs(float(normal @ n)) < np.cos(np.radians(WALL_ANGLE_TOLERANCE_DEG)):
                continue
            # where the mapped line crosses the true wall's normal through its midpoint
            offset = -(n @ mid + m.c / np.hypot(m.a, m.b)) / float(n @ normal)
            best = min(best, abs(float(offset)))
        errors.append(best)
    found = np.isfinite(errors)  # a true wall without a mapped line counts as infinitely off
    median = float(np.median(errors)) if errors else np.inf
    worst = float(np.max(errors)) if errors else np.inf
    return {
        "wall_error_median_m": median if np.isfinite(median) else None,
        "wall_error_max_m": worst if np.isfinite(worst) else None,
        "walls_found": int(found.sum()),
        "walls_true": len(true),
        "walls_mapped": len(mapped),
    }


def graph_wall_map(walls: Sequence[WallLine]) -> bool:
    """Whether a ``/uwb/walls`` map is wifi_graph_node's (``use_uwb_walls``), not uwb_node's:
    both publish there."""
    return bool(walls) and all(w.id.startswith(GRAPH_WALL_PREFIX) for w in walls)


def graph_wall_errors(
    mapped: Sequence[WallLine], true: Sequence[WallLine]
) -> dict[str, float | int | None]:
    """:func:`wall_errors` of the graph's walls, as ``graph_wall_error_median_m`` etc."""
    return {f"graph_{k}": v for k, v in wall_errors(mapped, true).items()}


#: the UWB paper, Section IV-B (Fig. 6): tracking of 19 waypoints, without and with the KF
PAPER_TRACKING = {"ls_error_max_m": 0.50, "ls_tracked": 4, "kf_error_max_m": 0.15, "kf_tracked": 14}
#: a waypoint is tracked when the estimate, as the tag passes it, is this close (the paper's
#: Fig. 6(b) bound)
TRACKED_WITHIN_M = 0.15


def waypoints_tracked(
    stamps_ns: np.ndarray,
    positions: np.ndarray,
    truth: Sequence[OdometrySample],
    tag_pose: Sequence[float],
    waypoints: Sequence[Sequence[float]],
) -> int:
    """How many waypoints the estimate (``positions`` (N, 2+) at ``stamps_ns``) tracks: at the
    estimate nearest in time to the true tag's closest pass, within ``TRACKED_WITHIN_M``."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    true_xy, covered = tag_positions(truth, stamps, tag_pose)
    estimate = np.asarray(positions)[covered, :2]
    tracked = 0
    for w in waypoints:
        nearest = int(np.argmin(np.linalg.norm(true_xy[:, :2] - np.asarray(w)[:2], axis=1)))
        tracked += int(np.linalg.norm(estimate[nearest] - true_xy[nearest, :2]) <= TRACKED_WITHIN_M)
    return tracked
