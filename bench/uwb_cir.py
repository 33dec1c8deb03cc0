"""UWB CIR processing speed, and its agreement with the DW1000 on real logs.

Figures: CIRs/s through ``analyse_cir`` (leading edge, reflections, SNR sigma) over every CIR
of the four Kolakowski (2018) DecaRanging logs (CC BY 4.0, doi:10.5281/zenodo.4742391), best of
several repeats in CPU time of one core, target >= 5,000; per log, the median |our first path -
the chip's HLP| (target <= 0.5 taps on LOS logs) and the chip's range error against the
surveyed 2D distance, by LOS label.
"""

import csv
import time
from pathlib import Path

import numpy as np

from uwb_node.cir import DW1000_SAMPLE_PERIOD_S, analyse_cir
from uwb_node.decaranging import LogCir, LogRange, open_log, read_log
from wais_ros.core.counters import Counters

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "uwb" / "kolakowski-2018"
LOGS = ("1", "3", "6", "12")
TARGET_CIRS_PER_S = 5_000
TARGET_HLP_TAPS = 0.5
REPEATS = 9


def _csv(name: str) -> list[dict[str, str]]:
    with (DATA / name).open() as f:
        return list(csv.DictReader(f))


def _distance(log: str) -> float:
    anchors = {r["location"]: (float(r["x"]), float(r["y"])) for r in _csv("anchors.csv")}
    tags = {r["location"]: (float(r["x"]), float(r["y"])) for r in _csv("tags.csv")}
    pair = {r["file_number"]: r for r in _csv("pairs.csv")}[log]
    a, t = anchors[pair["anchor_location"]], tags[pair["tag_location"]]
    return float(np.hypot(a[0] - t[0], a[1] - t[1]))


def main() -> int:
    labels = {r["file_id"]: r["label"] for r in _csv("labels.csv")}
    every: list[np.ndarray] = []
    hlp_ok = True
    print(f"{'log':>4} {'label':<9} {'CIRs':>5} {'bad hdr':>7} {'|ours-HLP| taps':>16} "
          f"{'range err m':>12}")  # fmt: skip
    for log in LOGS:
        counters = Counters("bench")
        with open_log(DATA / f"{log}.log.gz") as lines:
            records = list(read_log(lines, counters))
        cirs = [r for r in records if isinstance(r, LogCir)]
        every += [c.cir for c in cirs]
        ours = [analyse_cir(c.cir, DW1000_SAMPLE_PERIOD_S) for c in cirs]
        pairs = [(p, c) for p, c in zip(ours, cirs, strict=True) if p is not None]
        if len(pairs) < len(cirs):
            raise RuntimeError(f"{log}: {len(cirs) - len(pairs)} CIRs without a first path")
        hlp = float(np.median([abs(p.first_path_index - c.first_path_index) for p, c in pairs]))
        ranges = [r.range_m for r in records if isinstance(r, LogRange)]
        error = float(np.median(ranges)) - _distance(log)
        if labels[log] == "LOS":
            hlp_ok = hlp_ok and hlp <= TARGET_HLP_TAPS
        print(f"{log:>4} {labels[log]:<9} {len(cirs):>5} {counters['dropped/bad_header']:>7} "
              f"{hlp:>16.3f} {error:>12.3f}")  # fmt: skip
    # CPU time of this process: CIRs per second of one core, whatever else the machine runs.
    best = float("inf")
    for _ in range(REPEATS):
        start = time.process_time()
        for cir in every:
            analyse_cir(cir, DW1000_SAMPLE_PERIOD_S)
        best = min(best, time.process_time() - start)
    rate = len(every) / best
    speed_ok = rate >= TARGET_CIRS_PER_S
    print(f"\nCIR processing: {rate:,.0f} CIRs/s of CPU ({len(every)} CIRs, best of {REPEATS}), "
          f"target >= {TARGET_CIRS_PER_S:,}{'' if speed_ok else '  MISSED'}")  # fmt: skip
    print(f"first path vs HLP on LOS logs: target <= {TARGET_HLP_TAPS} taps"
          f"{'' if hlp_ok else '  MISSED'}")  # fmt: skip
    return 0 if speed_ok and hlp_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
