"""Real captures first: AP-side bearings and the phone's position on the muTrack 2022 data.

Three bcm4366c0 APs (cores 0, 1, 3 as a 5.75 cm ULA, 2.4 GHz channel 6, 20 MHz) received phone
D1 at six surveyed spots (``shared/data/wifi/mutrack-2022``, MIT, Yanbo Zhang). Per AP, the
median bearing error (PCAB) against the survey: uncalibrated, with the authors' ``calib/``
offsets (the convention found from the data, wais_ros.tools.evaluation.mutrack), and calibrated
by us on one spot, tested on the other five (every choice of spot: 30 pairs), and on one phone,
tested on the other three of the same capture (the raw captures: 24 pairs). Then the three
APs' bearings intersected (robust least squares): D1's position error. And the ingest: frames
decoded and given the radiotap monitor's RSSI.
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
        reports = [mutrack.evaluate_ap(ROOT, ap) for ap in mutrack.APS]
    finally:
        logging.disable(logging.NOTSET)
    print("D1 bearing error at the AP, median over 6 spots, deg (target <= 8)")
    print(
        f"  {'AP':4} {'uncalibrated':>12} {'authors calib':>13} {'ours, 1 spot':>12} "
        f"{'ours, 1 phone':>13}  truth deg"
    )
    missed = False
    for r in reports:
        best = min(np.median(r.authors_deg), np.median(r.one_spot_deg))
        missed |= best > TARGET_BEARING_MEDIAN_DEG
        print(
            f"  {r.ap:4} {np.median(r.uncalibrated_deg):12.1f} {np.median(r.authors_deg):13.1f} "
            f"{np.median(r.one_spot_deg):12.1f} "
            f"{np.median(mutrack.same_capture_deg(ROOT, r.ap)):13.1f}  "
            f"{np.round(r.truth_deg).astype(int).tolist()}"
        )
    errors = mutrack.position_errors(ROOT, {r.ap: r.authors_aoa for r in reports})
    missed |= np.median(errors) > TARGET_POSITION_MEDIAN_M
    print(
        f"D1 position, 3 APs' bearings intersected (authors calib): median {np.median(errors):.2f} "
        f"m, per spot {np.round(errors, 2).tolist()} (target <= {TARGET_POSITION_MEDIAN_M})"
    )
    print("ingest (csi_node, csiread-exact; tests/csi/test_mutrack_capture.py)")
    print("\n".join(_ingest_rows()))
    if missed:
        print("targets missed: see README, Real captures (multipath at 20 MHz, 3 antennas)")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
