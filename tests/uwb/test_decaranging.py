"""DecaRanging logs: the real ones parse, damage is counted and skipped, the chip agrees with us."""

import gzip
import math

import numpy as np
import pytest

from tests.uwb.shared import LOGS, distance_2d, label, log_path
from uwb_node.cir import DW1000_SAMPLE_PERIOD_S, analyse_cir
from uwb_node.config import UwbConfig
from uwb_node.decaranging import (
    CHIP_TIME_WRAP_S,
    LogCir,
    LogRange,
    log_measurements,
    log_start_ns,
    open_log,
    read_log,
)
from uwb_node.ingest import UwbIngest
from wais_ros.core.counters import Counters
from wais_ros.core.uwb import UwbCirSample, UwbRangeMeasurement

#: (CIRs, ranges, corrupt headers) of each log, counted by grep: ``RX OK WInd`` lines with
#: ``HLP``, ``Dist:`` lines, ``RX`` status lines that are not ``RX OK``
EXPECTED = {"1": (252, 126, 1), "3": (278, 139, 2), "6": (108, 54, 25), "12": (286, 143, 1)}


def _records(log: str) -> tuple[list[LogCir], list[LogRange], Counters]:
    counters = Counters("test")
    with open_log(log_path(log)) as lines:
        records = list(read_log(lines, counters))
    cirs = [r for r in records if isinstance(r, LogCir)]
    return cirs, [r for r in records if isinstance(r, LogRange)], counters


def _grep(log: str) -> tuple[int, int, int]:
    with gzip.open(log_path(log), "rt", errors="replace") as f:
        lines = f.read().splitlines()
    return (
        sum(1 for s in lines if s.startswith("RX OK WInd") and "HLP(" in s),
        sum(1 for s in lines if "Dist:" in s),
        sum(1 for s in lines if s.startswith("RX") and not s.startswith(("RX OK", "RX DATA"))),
    )


@pytest.mark.parametrize("log", LOGS)
def test_real_logs_parse_whole(log):
    cirs, ranges, counters = _records(log)
    assert _grep(log) == EXPECTED[log]
    assert (len(cirs), len(ranges), counters["dropped/bad_header"]) == EXPECTED[log]
    assert counters.dropped().keys() <= {"bad_header"}
    assert all(c.cir.shape == (1016,) and np.iscomplexobj(c.cir) for c in cirs)
    # The chip's first path and powers as logged (a few frames have HLP ~813 or RSL < FSL).
    assert all(600 < c.first_path_index < 900 for c in cirs)
    assert all(-120 < c.rsl_dbm < -40 and -120 < c.fsl_dbm < -40 for c in cirs)
    assert all(0.5 < r.range_m < 10 and 0 < r.tof_s < 40e-9 for r in ranges)


@pytest.mark.parametrize("log", ["1", "12"])
def test_our_first_path_is_within_half_a_tap_of_the_chips_on_los_logs(log):
    assert label(log) == "LOS"
    cirs, _, _ = _records(log)
    ours = [analyse_cir(c.cir, DW1000_SAMPLE_PERIOD_S) for c in cirs]
    assert all(p is not None for p in ours)
    chip = np.array([c.first_path_index for c in cirs])
    error = np.abs(np.array([p.first_path_index for p in ours]) - chip)
    assert np.median(error) <= 0.5
    assert np.median(error) <= 0.1  # measured 0.07 (log 1) and 0.06 (log 12)


def test_range_errors_against_the_survey_rank_los_nlos_ndp():
    """Median error against the 2D survey: LOS 0.18/0.22 m (antenna heights, chip bias), NLOS
    more, no direct path most."""
    error = {}
    for log in LOGS:
        _, ranges, _ = _records(log)
        error[log] = float(np.median([r.range_m for r in ranges])) - distance_2d(log)
    assert {label(log) for log in LOGS} == {"LOS", "NLOS", "NDP NLOS"}
    assert 0.1 < error["1"] < 0.3 and 0.1 < error["12"] < 0.3
    assert max(error["1"], error["12"]) < error["6"] < error["3"]


def test_stamps_follow_the_chip_clock_across_its_wrap():
    cirs, _, _ = _records("1")
    start = log_start_ns(log_path("1"))
    assert start == 1515412697 * 10**9  # File:20180108-115817, UTC
    items = list(log_measurements(cirs, start, "A1", "T1", "tag"))
    stamps = np.array([i.stamp_ns for i in items])
    assert stamps[0] == start and np.all(np.diff(stamps) > 0)
    rx = np.array([c.rx_time_s for c in cirs])
    assert np.any(np.diff(rx) < 0)  # the chip time wrapped during the log
    span = (stamps[-1] - stamps[0]) / 1e9
    assert CHIP_TIME_WRAP_S < span < 200  # ~129 s: about one exchange a second
    assert all(isinstance(i, UwbCirSample) and i.anchor_id == "A1" for i in items)


def test_a_range_is_stamped_with_the_cir_before_it():
    cirs, ranges, _ = _records("12")
    records = [cirs[0], cirs[1], ranges[0]]
    _, cir1, measured = log_measurements(records, 0, "A", "T", "tag")
    assert isinstance(measured, UwbRangeMeasurement) and measured.stamp_ns == cir1.stamp_ns
    assert measured.range_m == ranges[0].range_m and math.isnan(measured.anchor_position[0])


HEADER = (
    "RX OK WInd(0735), HLP(0745.3125), PSC(0274), SLP(0000.0000), RC(0095 3B8FDBD7), DCR(0), "
    "DCI(0), NTH(077A), T(83BD), RSL(-078.9641), FSL(-081.7507), RSMPL(31)"
)


def _dump(n: int = 1016) -> list[str]:
    return [HEADER, f"Accum Len {n}"] + [f"{k % 7 - 3}, {k % 5 - 2}" for k in range(n)]


@pytest.mark.parametrize(
    ("lines", "drop"),
    [
        (
            ["RX E\x00 WInd(0735), PSC(0264), CE(0000), RSL(-078.4), FSL(-081.8)", *_dump()[1:]],
            "bad_header",
        ),
        ([HEADER.replace("HLP(0745.3125)", "HLP(07"), *_dump()[1:]], "bad_header"),
        (_dump()[:500], "bad_dump"),  # the log ends inside a dump
        ([*_dump()[:400], "12, x7", *_dump()[402:]], "bad_dump"),
        ([HEADER, "Accum Len 99999"], "bad_dump"),
        (["Anchor ToF: 8.986 ns Dist: 2.69"], "bad_range_line"),
    ],
    ids=["rx-error", "garbled-hlp", "cut-dump", "garbled-tap", "over-long", "cut-range"],
)
def test_damage_is_counted_and_skipped(lines, drop):
    counters = Counters("test")
    records = list(read_log(lines + _dump(), counters))
    assert counters.dropped() == {drop: 1}
    assert len(records) == 1 and records[0].cir.shape == (1016,)  # the good dump after it


def test_a_dump_cut_by_the_next_header_keeps_that_header():
    counters = Counters("test")
    records = list(read_log(_dump()[:300] + _dump(), counters))
    assert counters.dropped() == {"bad_dump": 1} and len(records) == 1


def test_a_gzip_cut_short_keeps_what_it_holds(tmp_path):
    cut = tmp_path / "cut.log.gz"
    cut.write_bytes(log_path("12").read_bytes()[:400_000])
    counters = Counters("test")
    with open_log(cut) as lines:
        records = list(read_log(lines, counters))
    assert 50 < sum(isinstance(r, LogCir) for r in records) < 286
    assert counters["dropped/unreadable_rest"] == 1
    assert log_start_ns(cut) == log_start_ns(log_path("12")) > 0
    garbled = tmp_path / "garbled.log"
    garbled.write_text("File:20181399-115817_DecaWaveAllAccum.log, created by DecaRanging\n")
    assert log_start_ns(garbled) == 0


def test_a_fuzzed_log_never_raises():
    with open_log(log_path("6")) as f:
        original = f.read().splitlines()
    rng = np.random.default_rng(13)
    alphabet = list("0123456789-,. ()ABCDEFHLPRXOKWInd\x00\xff")
    for trial in range(20):
        lines = list(original[: 20000 + 1000 * trial])
        for i in rng.choice(len(lines), size=300, replace=False):
            action = rng.integers(4)
            if action == 0:
                lines[i] = lines[i][: rng.integers(len(lines[i]) + 1)]  # truncate
            elif action == 1:
                chars = list(lines[i])
                for j in rng.integers(0, max(1, len(chars)), size=3):
                    if chars:
                        chars[j] = str(rng.choice(alphabet))
                lines[i] = "".join(chars)  # garble
            elif action == 2:
                lines[i] = ""  # drop
            else:
                lines[i] = lines[i] + lines[rng.integers(len(lines))]  # two lines run together
        counters = Counters("fuzz")
        records = list(read_log(lines, counters))
        assert sum(counters.dropped().values()) > 0
        for r in records:
            if isinstance(r, LogCir):
                assert r.cir.size <= 1016 and np.all(np.isfinite(r.cir))
            else:
                assert math.isfinite(r.range_m)
        # The whole chain after the parser takes what it lets through.
        ingest = UwbIngest(UwbConfig(source="log", path="fuzzed"), counters)
        for item in log_measurements(records, 0, "A0", "T0", "tag"):
            if isinstance(item, UwbCirSample):
                assert ingest.cir(item) is item
            else:
                ingest.range(item)
