"""Real captures first: AP-side bearings and the phone's position on the muTrack 2022 data.

Three bcm4366c0 APs (cores 0, 1, 3 as a 5.75 cm ULA, 2.4 GHz channel 6, 20 MHz) received phone
D1 at six surveyed spots (``shared/data/wifi/mutrack-2022``, MIT, Yanbo Zhang). Per AP, the
median bearing error (PCAB) against the survey: uncalibrated, with the authors' ``calib/``
offsets (the convention found from the data, wais_ros.tools.evaluation.mutrack), and calibrated
by us on one spot, tested on the other five (every choice of spot: 30 pairs), and on one phone,
tested on the other three of the same capture (the raw captures: 24 pairs). Then the three
APs' bearings intersected (robust least squares): D1's position error. Both with PCAB (spatial
only) and ula_tof (joint AoA-ToF MUSIC, processing_node.ula_tof). Then the check that the error
is no per-capture offset of the receiver chains: the phase residuals against a plane wave from
the surveyed bearing spread as widely over the four phones of one capture as over D1's captures.
And the ingest: frames decoded and given the radiotap monitor's RSSI.
"""

import logging
import sys
from pathlib import Path

import numpy as np

from csi_node.radiotap import RadiotapRssi
from wais_ros.tools.evaluation import mutrack

ROOT = Path(__file__).resolve().parents[2] / "shared" / "data" / "wifi" / "mutrack-2022"
TARGET_BEARING_MEDIAN_DEG = 8.0
TARGET_POSITION_MEDIAN_M = 0.75


def _ingest_rows() -> list[str]:
    """Frames per capture and the share that got the monitor's RSSI."""
    rows = []
    for spot in mutrack.CAPTURED_SPOTS:
        rssi = RadiotapRssi(ROOT / "raw_trace1" / f"RTH_2G_20M_tr1_loc{spot}.pcap")
        for ap in mutrack.APS:
            path = ROOT / "raw_trace1" / f"CSI_2G_20M_{ap}_tr1_loc{spot}.pcap"
            frames = [f for fs in mutrack.capture_phone_frames(path).values() for f in fs]
            known = sum(rssi.fill(f).rssi != 0 for f in frames)
            rows.append(
                f"  {path.name}: {len(frames)} frames of 4 phones, RSSI from radiotap "
                f"{known / len(frames):.0%}"
            )
    return rows


def main() -> int:
    if not ROOT.is_dir():
        print(f"skipped: {ROOT} not found")
        return 0
    logging.disable(logging.WARNING)  # uncalibrated estimators warn once each
    try:
        reports = {
            algo: [mutrack.evaluate_ap(ROOT, ap, algo) for ap in mutrack.APS]
            for algo in mutrack.ALGOS
        }
    finally:
        logging.disable(logging.NOTSET)
    print("D1 bearing error at the AP, median over 6 spots, deg (target <= 8)")
    print(
        f"  {'algo':8} {'AP':4} {'uncalibrated':>12} {'authors calib':>13} {'ours, 1 spot':>12} "
        f"{'ours, 1 phone':>13}  truth deg"
    )
    missed = False
    for algo, per_ap in reports.items():
        for r in per_ap:
            best = min(np.median(r.authors_deg), np.median(r.one_spot_deg))
            missed |= best > TARGET_BEARING_MEDIAN_DEG
            # calibrated on one phone of a raw capture: PCAB only (ula_tof's costs minutes)
            phone = (
                f"{np.median(mutrack.same_capture_deg(ROOT, r.ap)):.1f}" if algo == "pcab" else "-"
            )
            print(
                f"  {algo:8} {r.ap:4} {np.median(r.uncalibrated_deg):12.1f} "
                f"{np.median(r.authors_deg):13.1f} {np.median(r.one_spot_deg):12.1f} "
                f"{phone:>13}  {np.round(r.truth_deg).astype(int).tolist()}"
            )
    for algo, per_ap in reports.items():
        errors = mutrack.position_errors(ROOT, {r.ap: r.authors_aoa for r in per_ap})
        missed |= np.median(errors) > TARGET_POSITION_MEDIAN_M
        print(
            f"D1 position, {algo}, 3 APs' bearings intersected (authors calib): median "
            f"{np.median(errors):.2f} m, per spot {np.round(errors, 2).tolist()} "
            f"(target <= {TARGET_POSITION_MEDIAN_M})"
        )
    print(
        "plane-wave phase residual spread, cores 1 / 3 vs 0, deg: 4 phones of one capture | D1's 6"
    )
    for ap in mutrack.APS:
        within, across = mutrack.offset_check(ROOT, ap)
        print(f"  {ap}: {within[0]:.0f} / {within[1]:.0f} | {across[0]:.0f} / {across[1]:.0f}")
    print("ingest (csi_node, csiread-exact; tests/csi/test_mutrack_capture.py)")
    print("\n".join(_ingest_rows()))
    if missed:
        print("targets missed: see README, Real captures (multipath at 20 MHz, 3 antennas)")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
