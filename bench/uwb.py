"""UWB benchmark: the UWB paper's chamber row beside ours, and the room's figures.

Chamber (paper Section IV-A): one anchor, one tag 7.010 m away, a metal panel whose reflection
travels 4.699 + 4.547 m. The paper read the two CIR peaks at 747 and 754 ns (7 ns = 2.09 m) and
estimated 7.156 m (14.6 cm off). Ours: the same formula with the panel reflection's excess from
uwb_node's CIR processing (sub-tap), on ``uwb-chamber``; and the paper's whole-tap reading on
our CIRs. Room (``uwb-room``, Fig. 7/8): LOS range error, and how many first-order wall
reflections CIR processing finds among those >= 6 dB above its noise floor. Then uwb_node's back
end on the room (Fig. 6: LS alone, the KF fed by LS fixes as the paper, the KF fed by each
range; error and waypoints tracked beside the paper's; the walls mapped), on the real Hanyang
ranges (LOS and NLOS Trajectory A case 1: 2D RMSE beside the authors' LS and ESKF) and its CPU
cost per range.
"""

import time
from pathlib import Path

import numpy as np

from bench.recordings import recording
from uwb_node.localiser import LocaliserConfig, UwbLocaliser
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
HANYANG = Path(__file__).resolve().parents[2] / "shared" / "data" / "uwb" / "hanyang-2024"


def _horizontal_errors(stamps, positions, truth, tag_pose) -> np.ndarray:
    from wais_ros.tools.evaluation.uwb import tag_positions

    true_xy, covered = tag_positions(truth, np.asarray(stamps), tag_pose)
    return np.linalg.norm(np.asarray(positions)[covered, :2] - true_xy[:, :2], axis=1)


def room_tracking(bag: Path) -> tuple[list, list]:
    """Fig. 6 rows (method, median, max, tracked) and the figures of the room's back end."""
    _, tag_pose = uwb_truth(bag / "params.yaml")
    scenario = load_scenario("uwb-room")
    route = scenario.robot.route
    rows, figures = [], []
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


def hanyang_tracking() -> tuple[list, list, float]:
    """Hanyang rows (case, ours LS, ours KF, authors' LS, ESKF), figures, CPU s per range."""
    from wais_ros.tools.ingest_hanyang import AUTHORS_RMSE_2D, TAG_HEIGHT_M, read_hanyang

    rows, figures, cpu, ranges = [], [], 0.0, 0
    for case in ("LOS", "NLOS"):
        data = read_hanyang(HANYANG / "dynamic" / f"{case}_Trajectory_A_Case_1")
        trajectory = PoseTrajectory.from_samples(data.truth)
        rmse = {}
        for mode in ("fix", "range"):
            localiser = UwbLocaliser(LocaliserConfig(track_mode=mode), data.anchors, TAG_HEIGHT_M)
            t0 = time.process_time()
            poses = [p for r in data.ranges for p in localiser.range(r)]
            cpu += time.process_time() - t0
            ranges += len(data.ranges)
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
        best = min(rmse["kf_fix"], rmse["kf_range"])
        figures.append(
            (
                f"Hanyang {case} 2D RMSE, best KF (m)",
                best,
                f"<= {TARGET_HANYANG_RMSE_M}",
                best <= TARGET_HANYANG_RMSE_M,
            )
        )
    return rows, figures, cpu / max(ranges, 1)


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
    found = reflection_detection(room.ranges, room.truth, load_scenario("uwb-room"))
    figures = [
        ("chamber |range error| (m)", abs(error), f"<= {TARGET_CHAMBER_ERROR_M}", chamber_ok),
        (
            "room LOS range error median (m)",
            ranges["range_error_median_m"],
            f"<= {TARGET_RANGE_MEDIAN_M}",
            ranges["range_error_median_m"] <= TARGET_RANGE_MEDIAN_M,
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
        rows, real, per_range_s = hanyang_tracking()
        print("\nHanyang (real DW1000, RTK truth) Trajectory A case 1, 2D RMSE (m)")
        print(f"{'case':<6} {'our LS':>7} {'KF(fix)':>8} {'KF(rng)':>8} {'auth LS':>8} {'ESKF':>6}")
        for case, ls, kf_fix, kf_range, a_ls, a_eskf in rows:
            print(
                f"{case:<6} {ls:>7.3f} {kf_fix:>8.3f} {kf_range:>8.3f} {a_ls:>8.3f} {a_eskf:>6.3f}"
            )
        figures += real
        share = per_range_s * 100.0
        print(f"\nback end CPU: {1e6 * per_range_s:.0f} us per range (LS fix per cycle + KF)")
        figures.append(
            (
                "KF + LS at 100 Hz ranging (share of a core)",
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
