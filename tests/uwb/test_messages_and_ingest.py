"""UWB measurements <-> messages, the anchors list, and the ingest rule (a range takes its CIR)."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.uwb.shared import log_path
from uwb_node.cir import DW1000_SAMPLE_PERIOD_S, analyse_cir
from uwb_node.config import UwbConfig
from uwb_node.ingest import UwbIngest
from wais_ros.core.bags.io import read_messages
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.errors import ConfigError
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.uwb import (
    UwbCirSample,
    UwbRangeMeasurement,
    cir_from_msg,
    parse_anchors,
    range_from_msg,
    uwb_cir_msg,
    uwb_range_msg,
)

KITS = {"rosbags": RosbagsKit, "rclpy": RclpyKit}
BIN = Path(sys.executable).parent


def _pulse(anchor: str = "A0", tag: str = "T0", stamp: int = 5) -> UwbCirSample:
    taps = np.arange(1016)
    rng = np.random.default_rng(0)
    cir = 1000 * np.exp(-((taps - 745.2) ** 2) / 1.28) + 400 * np.exp(-((taps - 752.0) ** 2) / 1.28)
    cir = cir + rng.standard_normal(1016) + 1j * rng.standard_normal(1016)
    return UwbCirSample(stamp, anchor, tag, DW1000_SAMPLE_PERIOD_S, cir, 745.0, "uwb_tag")


@pytest.mark.parametrize("kit", sorted(KITS))
def test_cir_and_range_round_trip(kit):
    k = KITS[kit]()
    sample = _pulse()
    back = cir_from_msg(uwb_cir_msg(k, sample))
    assert np.array_equal(back.cir, sample.cir)
    assert (back.stamp_ns, back.anchor_id, back.tag_id, back.frame_id) == (5, "A0", "T0", "uwb_tag")
    assert (back.sample_period_s, back.first_path_index) == (DW1000_SAMPLE_PERIOD_S, 745.0)
    r = UwbRangeMeasurement(
        7, "A0", "T0", 2.5, 0.05, np.array([1.0, 2.0, 3.0]), np.array([0.9, 2.0]),
        np.array([-3.0, -9.5]), "uwb_tag",
    )  # fmt: skip
    back_r = range_from_msg(uwb_range_msg(k, r))
    assert (back_r.range_m, back_r.range_sigma_m, back_r.frame_id) == (2.5, 0.05, "uwb_tag")
    for name in ("anchor_position", "reflection_excess_m", "reflection_power_db"):
        assert np.array_equal(getattr(back_r, name), getattr(r, name))
    unknown = range_from_msg(uwb_range_msg(k, UwbRangeMeasurement(1, "A", "T", 1.0)))
    assert np.all(np.isnan(unknown.anchor_position)) and unknown.reflection_excess_m.size == 0
    no_index = UwbCirSample(1, "A", "T", 1e-9, np.ones(3))
    assert math.isnan(cir_from_msg(uwb_cir_msg(k, no_index)).first_path_index)


def test_messages_with_unequal_arrays_are_rejected():
    k = RosbagsKit()
    msg = uwb_cir_msg(k, _pulse())
    msg.cir_imag = msg.cir_imag[:-1]
    with pytest.raises(ValueError, match="cir_real/cir_imag"):
        cir_from_msg(msg)
    uneven = UwbRangeMeasurement(1, "A", "T", 1.0, 0.0, np.zeros(3), np.ones(2), np.ones(1))
    msg = uwb_range_msg(k, uneven)
    with pytest.raises(ValueError, match="reflection_excess/power"):
        range_from_msg(msg)


def test_anchors_parameter():
    anchors = parse_anchors(["A1=1,2,3", " 0CA8 = -1.5, 0, 2.25"])
    assert list(anchors) == ["A1", "0CA8"]
    np.testing.assert_array_equal(anchors["0CA8"], [-1.5, 0.0, 2.25])
    bad_lists = (["A1"], ["A1=1,2"], ["=1,2,3"], ["A=1,2,x"], ["A=1,nan,0"], ["A=1,2,3", "A=0,0,0"])
    for bad in bad_lists:
        with pytest.raises(ConfigError, match="anchors"):
            parse_anchors(bad)


def test_a_range_takes_the_sigma_and_reflections_of_its_own_cir():
    ingest = UwbIngest(UwbConfig(source="log", path="x", anchors=["A0=1,2,3"]))
    sample = _pulse()
    assert ingest.cir(sample) is sample
    paths = analyse_cir(sample.cir, DW1000_SAMPLE_PERIOD_S)
    r = ingest.range(UwbRangeMeasurement(6, "A0", "T0", 2.5))
    assert r.range_m == 2.5 and r.range_sigma_m == paths.range_sigma_m > 0
    np.testing.assert_array_equal(r.reflection_excess_m, paths.reflection_excess_m)
    assert abs(r.reflection_excess_m[0] - 6.8 * DW1000_SAMPLE_PERIOD_S * 299792458.0) < 0.05
    np.testing.assert_array_equal(r.anchor_position, [1.0, 2.0, 3.0])
    # The next range of the pair has no CIR of its own: it passes as it came.
    again = ingest.range(UwbRangeMeasurement(7, "A0", "T0", 2.6))
    assert again.range_sigma_m == 0.0 and again.reflection_excess_m.size == 0
    # Another anchor's CIR is not this pair's.
    ingest.cir(_pulse(anchor="A9"))
    assert ingest.range(UwbRangeMeasurement(8, "A0", "T0", 2.7)).range_sigma_m == 0.0
    assert ingest.snapshot() == {"cir": 2, "range": 3}


def test_other_tags_bad_ranges_and_pathless_cirs_are_counted():
    ingest = UwbIngest(UwbConfig(source="log", path="x", tag_id="T0"))
    assert ingest.cir(_pulse(tag="T1")) is None
    assert ingest.range(UwbRangeMeasurement(1, "A0", "T1", 2.0)) is None
    assert ingest.range(UwbRangeMeasurement(1, "A0", "T0", math.nan)) is None
    assert ingest.range(UwbRangeMeasurement(1, "A0", "T0", -1.0)) is None
    noise = UwbCirSample(2, "A0", "T0", DW1000_SAMPLE_PERIOD_S, np.zeros(1016, complex))
    ingest.cir(noise)
    assert ingest.range(UwbRangeMeasurement(3, "A0", "T0", 2.0)).range_sigma_m == 0.0
    assert ingest.counters.dropped() == {"other_tag": 2, "bad_range": 2, "no_cir_path": 1}


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"source": "usb"}, "source: 'usb'"),
        ({"source": "log"}, "path: source 'log'"),
        ({"source": "serial", "port": ""}, "port:"),
        ({"rate": -1.0, "path": "x", "source": "bag"}, "rate:"),
        ({"tag_pose": [0.0]}, "tag_pose:"),
        ({"anchors": ["A0=1,2"]}, "anchors:"),
        ({"threshold_sigma": 0.0}, "threshold_sigma"),
    ],
)
def test_bad_parameters_are_start_up_errors(values, message):
    with pytest.raises(ConfigError, match=message):
        UwbIngest(UwbConfig(**values))


def test_wais_ingest_turns_a_decaranging_log_into_uwb_topics(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(
        "uwb_node:\n  ros__parameters:\n    anchors: ['A0=7.76,8.1,0.0']\n    source_tag_id: 'T7'\n"
    )
    out = tmp_path / "bag"
    command = [str(BIN / "wais"), "ingest", str(log_path("1")), "--out", str(out)]
    result = subprocess.run(
        [*command, "--params", str(params)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert "/uwb/cir 252, /uwb/range 126" in result.stdout
    assert "dropped/bad_header=1" in result.stdout
    messages = list(read_messages(out))
    cirs = [cir_from_msg(m.msg) for m in messages if m.topic == "/uwb/cir"]
    ranges = [range_from_msg(m.msg) for m in messages if m.topic == "/uwb/range"]
    assert len(cirs) == 252 and len(ranges) == 126
    assert all(r.tag_id == "T7" and r.anchor_id == "A0" for r in ranges)
    assert all(r.range_sigma_m > 0 and r.reflection_excess_m.size > 0 for r in ranges)
    assert all(np.all(np.diff(r.reflection_excess_m) > 0) for r in ranges)
    np.testing.assert_array_equal(ranges[0].anchor_position, [7.76, 8.1, 0.0])
    assert ranges[0].range_m == 2.693148  # the chip's two-way range, as logged
    stamps = [m.stamp_ns for m in messages]
    assert stamps == sorted(stamps) and stamps[0] == 1515412697 * 10**9
