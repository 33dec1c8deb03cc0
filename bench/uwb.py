"""UWB benchmark: the UWB paper's chamber row beside ours, and the room's figures.

Chamber (paper Section IV-A): one anchor, one tag 7.010 m away, a metal panel whose reflection
travels 4.699 + 4.547 m. The paper read the two CIR peaks at 747 and 754 ns (7 ns = 2.09 m) and
estimated 7.156 m (14.6 cm off). Ours: the same formula with the panel reflection's excess from
uwb_node's CIR processing (sub-tap), on ``uwb-chamber``; and the paper's whole-tap reading on
our CIRs. Room (``uwb-room``, Fig. 7/8): LOS range error, and how many first-order wall
reflections CIR processing finds among those >= 6 dB above its noise floor. Then uwb_node's back
end on the room (Fig. 6: LS alone, the KF fed by LS fixes as the paper, the KF fed by each
range; error and waypoints tracked beside the paper's; the walls mapped), on the real Hanyang
ranges (LOS and NLOS Trajectory A case 1: 2D RMSE beside the authors' LS and ESKF; also the
range-mode KF's fixed-lag smoothed track, ``SMOOTH_LAG_S``) and its CPU cost per range in each
track mode (the least of ``CPU_PASSES`` runs: load only ever adds time).
"""

import math
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bench.recordings import recording
from uwb_node.localiser import LocaliserConfig, TagPose, UwbLocaliser
from uwb_node.tracker import MODES
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.trajectory import PoseTrajectory
from wais_ros.tools.evaluation.uwb import (
    PAPER_CHAMBER,
    PAPER_TRACKING,
    chamber_figures,
    chamber_rows,
    range_errors,
    reflection_detection,
    uwb_figures,
    uwb_truth,
    wall_errors,
    walls_from_msg,
    waypoints_tracked,
)
from wais_ros.tools.ingest_hanyang import HanyangData
from wais_ros.tools.sim import load_scenario
from wais_ros.tools.uwb_run import process_recording

TARGET_CHAMBER_ERROR_M = 0.03
TARGET_RANGE_MEDIAN_M = 0.05
TARGET_FOUND_RATE = 0.90
TARGET_EXCESS_ERROR_M = 0.10
TARGET_TRACK_MEDIAN_M = 0.10
TARGET_WALL_ERROR_M = 0.30
TARGET_HANYANG_RMSE_M = 0.5
#: KF + LS at 100 Hz ranging: at most this share of a core
TARGET_CPU_SHARE = 0.02
#: Hanyang runs per case and track mode for the CPU figure (the least is taken)
CPU_PASSES = 3
#: the fixed lag of the smoothed Hanyang track (each state has this to twice this behind it)
SMOOTH_LAG_S = 2.0
#: uwb_node's default track mode, on which the CPU target is read
DEFAULT_MODE = LocaliserConfig().track_mode
HANYANG = Path(__file__).resolve().parents[2] / "shared" / "data" / "uwb" / "hanyang-2024"

#: a figure: its name, value, target and whether it is met
Figure = tuple[str, float | None, str, bool]
#: a Fig. 6 row: the method, its errors (m; None: the paper's), its bound (m), waypoints tracked
TrackRow = tuple[str, np.ndarray | None, float | None, float]
#: a Hanyang row: the case, our LS, KF (fixes), KF (ranges), the authors' LS and ESKF RMSE (m)
HanyangRow = tuple[str, float, float, float, float, float]


def _horizontal_errors(
    stamps: np.ndarray,
    positions: np.ndarray,
    truth: list[OdometrySample],
    tag_pose: Sequence[float],
) -> np.ndarray:
    from wais_ros.tools.evaluation.uwb import tag_positions

    true_xy, covered = tag_positions(truth, np.asarray(stamps), tag_pose)
    errors: np.ndarray = np.linalg.norm(np.asarray(positions)[covered, :2] - true_xy[:, :2], axis=1)
    return errors


def room_tracking(bag: Path) -> tuple[list[TrackRow], list[Figure]]:
    """Fig. 6 rows (method, median, max, tracked) and the figures of the room's back end."""
    _, tag_pose = uwb_truth(bag / "params.yaml")
    scenario = load_scenario("uwb-room")
    route = scenario.robot.route
    rows: list[TrackRow] = []
    figures: list[Figure] = []
    paper = PAPER_TRACKING
    rows.append(("paper: LS alone (Fig. 6a)", None, paper["ls_error_max_m"], paper["ls_tracked"]))
    rows.append(("paper: LS + KF (Fig. 6b)", None, paper["kf_error_max_m"], paper["kf_tracked"]))
    results = {}
    for mode in ("fix", "range"):
        rec = process_recording(bag, bag / "params.yaml", track_mode=mode)
        results[mode] = rec
        if mode == "fix":
            fixes = [(p.stamp_ns, p.fix.position) for p in rec.poses if p.fix is not None]
            stamps = np.array([f[0] for f in fixes])
            xy = np.array([f[1] for f in fixes])
            e = _horizontal_errors(stamps, xy, rec.truth, tag_pose)
            n = waypoints_tracked(stamps, xy, rec.truth, tag_pose, route)
            rows.append(("ours: LS alone (one fix per TDMA cycle)", e, None, n))
        stamps = np.array([p.stamp_ns for p in rec.poses])
        xy = np.array([p.position for p in rec.poses])
        e = _horizontal_errors(stamps, xy, rec.truth, tag_pose)
        n = waypoints_tracked(stamps, xy, rec.truth, tag_pose, route)
        label = (
            "ours: KF fed LS fixes (the paper's)" if mode == "fix" else "ours: KF fed each range"
        )
        rows.append((label, e, None, n))
        if mode == "range":
            figures.append(
                (
                    "room tag track median, KF (m)",
                    float(np.median(e)),
                    f"<= {TARGET_TRACK_MEDIAN_M}",
                    float(np.median(e)) <= TARGET_TRACK_MEDIAN_M,
                )
            )
    from wais_ros.core.bags.io import read_messages

    truth_walls = []
    for m in read_messages(bag, ["/ground_truth/walls"]):
        truth_walls = walls_from_msg(m.msg)
    walls = wall_errors(results["range"].walls, truth_walls)
    value = walls["wall_error_median_m"]
    figures.append(
        (
            f"room walls: median offset ({walls['walls_found']}/{walls['walls_true']}) (m)",
            value if value is not None else float("inf"),
            f"<= {TARGET_WALL_ERROR_M}",
            value is not None and value <= TARGET_WALL_ERROR_M,
        )
    )
    return rows, figures


def _timed_track(mode: str, data: HanyangData, passes: int) -> tuple[list[TagPose], float]:
    """The localiser's poses over one case and the least process time of ``passes`` runs (a
    loaded machine only ever adds time)."""
    from wais_ros.tools.ingest_hanyang import TAG_HEIGHT_M

    best, poses = math.inf, []
    for _ in range(passes):
        localiser = UwbLocaliser(LocaliserConfig(track_mode=mode), data.anchors, TAG_HEIGHT_M)
        t0 = time.process_time()
        poses = [p for r in data.ranges for p in localiser.range(r)]
        best = min(best, time.process_time() - t0)
    return poses, best


def _smoothed_rmse(data: HanyangData, trajectory: PoseTrajectory) -> float:
    """2D RMSE of the range-mode KF's fixed-lag smoothed track (``SMOOTH_LAG_S``)."""
    from wais_ros.tools.ingest_hanyang import TAG_HEIGHT_M

    config = LocaliserConfig(track_mode="range", track_smooth_lag_s=SMOOTH_LAG_S)
    localiser = UwbLocaliser(config, data.anchors, TAG_HEIGHT_M)
    poses = []
    for r in data.ranges:
        localiser.range(r)
        poses += localiser.smoothed()
    poses += localiser.smoothed(final=True)
    stamps = np.array([p.stamp_ns for p in poses])
    covered = trajectory.covers(stamps)
    true_xy = trajectory.at(stamps[covered]).matrices()[:, :2, 3]
    xy = np.array([p.position[:2] for p in poses])[covered]
    return float(np.sqrt(np.mean(np.sum((xy - true_xy) ** 2, axis=1))))


def hanyang_tracking(
    passes: int = CPU_PASSES,
) -> tuple[list[HanyangRow], list[Figure], dict[str, float]]:
    """Hanyang rows (case, ours LS, ours KF, authors' LS, ESKF), figures, and the CPU seconds
    per range of each track mode (per case the least of ``passes`` runs)."""
    from wais_ros.tools.ingest_hanyang import AUTHORS_RMSE_2D, read_hanyang

    rows: list[HanyangRow] = []
    figures: list[Figure] = []
    cpu = dict.fromkeys(MODES, 0.0)
    ranges = 0
    for case in ("LOS", "NLOS"):
        data = read_hanyang(HANYANG / "dynamic" / f"{case}_Trajectory_A_Case_1")
        trajectory = PoseTrajectory.from_samples(data.truth)
        rmse = {}
        ranges += len(data.ranges)
        for mode in MODES:
            poses, seconds = _timed_track(mode, data, passes)
            cpu[mode] += seconds
            for name, items in (
                ("ls", [(p.stamp_ns, p.fix.position) for p in poses if p.fix is not None]),
                ("kf", [(p.stamp_ns, p.position) for p in poses]),
            ):
                if mode == "range" and name == "ls":
                    continue
                stamps, index = np.unique([i[0] for i in items], return_index=True)
                xy = np.array([i[1] for i in items])[index]
                covered = trajectory.covers(stamps)
                true_xy = trajectory.at(stamps[covered]).matrices()[:, :2, 3]
                error = np.linalg.norm(xy[covered, :2] - true_xy, axis=1)
                rmse[f"{name}_{mode}"] = float(np.sqrt(np.mean(error**2)))
        authors = AUTHORS_RMSE_2D[case]
        rows.append((case, rmse["ls_fix"], rmse["kf_fix"], rmse["kf_range"], *authors))
        smoothed = _smoothed_rmse(data, trajectory)
        figures.append(
            (
                f"Hanyang {case}, KF(rng) smoothed {SMOOTH_LAG_S:g}-{2 * SMOOTH_LAG_S:g} s (m)",
                smoothed,
                f"<= {TARGET_HANYANG_RMSE_M}",
                smoothed <= TARGET_HANYANG_RMSE_M,
            )
        )
        best = min(rmse["kf_fix"], rmse["kf_range"])
        figures.append(
            (
                f"Hanyang {case} 2D RMSE, best KF (m)",
                best,
                f"<= {TARGET_HANYANG_RMSE_M}",
                best <= TARGET_HANYANG_RMSE_M,
            )
        )
    return rows, figures, {mode: seconds / max(ranges, 1) for mode, seconds in cpu.items()}


def main() -> int:
    bag = recording("uwb-chamber")
    chamber = chamber_figures(process_recording(bag, bag / "params.yaml").cirs)
    error = chamber.error_m
    print(
        f"\nchamber: anchor-tag {PAPER_CHAMBER['range_m']:.3f} m, panel path "
        f"{PAPER_CHAMBER['panel_path_m']:.3f} m (range = panel path - excess)"
    )
    print(f"{'method':<40} {'TDoA':>10} {'excess m':>9} {'range m':>8} {'err cm':>7}")
    for method, tdoa, excess, estimate, err in chamber_rows(chamber):
        print(f"{method:<40} {tdoa:>10} {excess:>9} {estimate:>8} {err:>7}")
    chamber_ok = abs(error) <= TARGET_CHAMBER_ERROR_M

    bag = recording("uwb-room")
    room = process_recording(bag, bag / "params.yaml")
    anchors, tag_pose = uwb_truth(bag / "params.yaml")
    ranges = uwb_figures(range_errors(room.ranges, room.truth, anchors, tag_pose))
    range_median = ranges["range_error_median_m"]
    found = reflection_detection(room.ranges, room.truth, load_scenario("uwb-room"))
    figures: list[Figure] = [
        ("chamber |range error| (m)", abs(error), f"<= {TARGET_CHAMBER_ERROR_M}", chamber_ok),
        (
            "room LOS range error median (m)",
            range_median,
            f"<= {TARGET_RANGE_MEDIAN_M}",
            range_median is not None and range_median <= TARGET_RANGE_MEDIAN_M,
        ),
        ("room range bias median (m)", ranges["range_bias_median_m"], "-", True),
        (
            f"room reflections found (of {found['reflections_eligible']})",
            found["reflection_found_rate"],
            f">= {TARGET_FOUND_RATE}",
            (found["reflection_found_rate"] or 0.0) >= TARGET_FOUND_RATE,
        ),
        (
            "room excess error median, found (m)",
            found["reflection_excess_error_median_m"],
            f"<= {TARGET_EXCESS_ERROR_M}",
            (found["reflection_excess_error_median_m"] or 1.0) <= TARGET_EXCESS_ERROR_M,
        ),
    ]
    rows, tracking = room_tracking(bag)
    print("\nroom tracking (Fig. 6; a waypoint is tracked when within 0.15 m as the tag passes)")
    print(f"{'method':<42} {'median m':>9} {'max m':>7} {'waypoints':>10}")
    for method, e, bound, n in rows:
        median = f"{np.median(e):.3f}" if e is not None else "-"
        worst = f"{np.max(e):.3f}" if e is not None else f"<{bound:.2f}"
        print(f"{method:<42} {median:>9} {worst:>7} {f'{n}/19':>10}")
    figures += tracking
    if HANYANG.exists():
        hanyang, real, per_range_s = hanyang_tracking()
        print("\nHanyang (real DW1000, RTK truth) Trajectory A case 1, 2D RMSE (m)")
        print(f"{'case':<6} {'our LS':>7} {'KF(fix)':>8} {'KF(rng)':>8} {'auth LS':>8} {'ESKF':>6}")
        for case, ls, kf_fix, kf_range, a_ls, a_eskf in hanyang:
            print(
                f"{case:<6} {ls:>7.3f} {kf_fix:>8.3f} {kf_range:>8.3f} {a_ls:>8.3f} {a_eskf:>6.3f}"
            )
        figures += real
        print(f"\nback end CPU per range (LS fix per cycle + KF; least of {CPU_PASSES} passes)")
        for mode, seconds in per_range_s.items():
            share = 100 * seconds
            print(f" track_mode {mode:<6} {1e6 * seconds:4.0f} us; 100 Hz: {share:.1%} of a core")
        share = per_range_s[DEFAULT_MODE] * 100.0
        figures.append(
            (
                f"KF + LS at 100 Hz ranging, {DEFAULT_MODE} (core)",
                share,
                f"<= {TARGET_CPU_SHARE}",
                share <= TARGET_CPU_SHARE,
            )
        )
    print(f"\n{'figure':<40} {'value':>8} {'target':>8}")
    for name, value, target, ok in figures:
        mark = "" if ok else "  MISSED"
        print(f"{name:<40} {value:>8.3f} {target:>8}{mark}")
    return 0 if all(ok for *_, ok in figures) else 1


if __name__ == "__main__":
    raise SystemExit(main())
