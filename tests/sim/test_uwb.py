"""The simulator's DW1000: paths, accumulator, leading edge, two-way ranging, the recording."""

import re

import numpy as np
import pytest
import yaml

from wais_ros.core.bags.io import read_messages, topics_of
from wais_ros.core.errors import ConfigError
from wais_ros.core.subcarriers import SPEED_OF_LIGHT
from wais_ros.core.uwb import cir_from_msg, parse_anchors, range_from_msg
from wais_ros.tools.sim import load_scenario, simulate
from wais_ros.tools.sim.floorplan import FloorPlan
from wais_ros.tools.sim.scenario import scenario_from_mapping
from wais_ros.tools.sim.scenario_files import read_raw, resolve_scenario_path
from wais_ros.tools.sim.uwb import (
    ACCUMULATOR_TAPS,
    SAMPLE_PERIOD_S,
    UwbRadioSpec,
    accumulate,
    antenna_delay_taps,
    ds_twr_range,
    leading_edge,
    timestamp_error_s,
    uwb_paths,
)

RADIO = UwbRadioSpec()
TAP_M = SAMPLE_PERIOD_S * SPEED_OF_LIGHT


def _plan(walls, penetration=25.0, reflection=6.0) -> FloorPlan:
    walls = np.asarray(walls, dtype=np.float64).reshape(-1, 2, 2)
    n = len(walls)
    return FloorPlan(walls[:, 0], walls[:, 1], np.full(n, penetration), np.full(n, reflection))


def _timestamp_errors_m(plan, excess, anchor, tag, n=300, radio=RADIO, seed=0):
    paths = uwb_paths(np.array(anchor), np.tile(tag, (n, 1)), plan, excess, radio)
    acc = accumulate(paths, n, radio, np.random.default_rng(seed))
    return timestamp_error_s(acc, radio, antenna_delay_taps(radio)) * SPEED_OF_LIGHT, acc


def test_reflection_delay_is_the_image_source_excess():
    # one wall at y = 3: the reflection of an anchor and a tag both at y = 1, 4 m apart,
    # travels 2 * sqrt(2^2 + 2^2) = 5.657 m
    plan = _plan([[-5, 3], [10, 3]])
    anchor, tag = np.array([0.0, 1.0, 1.0]), np.array([[4.0, 1.0, 1.0]])
    paths = uwb_paths(anchor, tag, plan, np.zeros(1), RADIO)
    assert np.allclose(np.sort(paths.length_m), [4.0, 2 * np.hypot(2.0, 2.0)])
    acc = accumulate(paths, 1, RADIO, np.random.default_rng(1))
    assert acc.cir.shape == (1, ACCUMULATOR_TAPS)
    magnitude = np.abs(acc.cir[0])
    direct, reflected = np.sort(acc.arrival_tap)
    assert int(np.argmax(magnitude)) in (int(np.floor(direct)), int(np.ceil(direct)))
    # the reflection's pulse stands out of the noise where the geometry puts it
    assert magnitude[round(reflected)] > 10 * np.median(magnitude)
    assert (reflected - direct) * TAP_M == pytest.approx(2 * np.hypot(2.0, 2.0) - 4.0, abs=1e-9)


def test_leading_edge_is_calibrated_at_high_snr_and_late_at_low_snr():
    plan = _plan([[-5, 30], [10, 30]])  # far away: a clean direct path
    strong, _ = _timestamp_errors_m(plan, np.zeros(1), [0, 0, 1], [5, 0, 1])
    weak_radio = UwbRadioSpec(tx_power_dbm=-30.0)  # 16 dB less: ~3 dB above the threshold
    weak, _ = _timestamp_errors_m(plan, np.zeros(1), [0, 0, 1], [5, 0, 1], radio=weak_radio)
    assert abs(np.median(strong)) < 0.03  # the antenna-delay calibration holds
    assert np.median(weak) > np.median(strong) + 0.05  # DW1000: weak signals range long
    assert np.std(weak) > np.std(strong)


def test_nlos_wall_lengthens_the_range_by_its_excess_delay():
    plan = _plan([[2.5, -5], [2.5, 5]], penetration=10.0)  # a wall between anchor and tag
    loud = UwbRadioSpec(tx_power_dbm=0.0)  # a strong first path even through the wall
    n, anchor, tag = 200, np.array([0.0, 0.0, 1.0]), np.array([6.0, 0.5, 1.0])
    paths = uwb_paths(anchor, np.tile(tag, (n, 1)), plan, np.array([0.25]), loud)
    assert paths.nlos.all()
    receptions = [accumulate(paths, n, loud, np.random.default_rng(k)) for k in range(3)]
    errors = tuple(timestamp_error_s(a, loud, antenna_delay_taps(loud)) for a in receptions)
    tof = paths.length_m / SPEED_OF_LIGHT  # the direct path, the only one here
    ranges = ds_twr_range(tof, errors, np.full(n, 3.0), np.full(n, -4.0), loud)
    true = np.linalg.norm(tag - anchor)
    assert np.median(ranges) - true == pytest.approx(0.25, abs=0.03)


def test_first_path_too_weak_loses_the_frame():
    plan = _plan([[2.5, -5], [2.5, 5]], penetration=200.0)
    errors, acc = _timestamp_errors_m(plan, np.zeros(1), [0, 0, 1], [5, 0, 1], n=20)
    assert np.all(np.isnan(errors))
    assert np.all(np.isnan(leading_edge(acc.cir, RADIO)))


def test_ds_twr_cancels_clock_offsets_single_sided_would_not():
    tof = np.full(4, 7.010 / SPEED_OF_LIGHT)
    zero = np.zeros(4)
    ppm_a, ppm_t = np.array([20.0, -20.0, 5.0, 0.0]), np.array([-20.0, 20.0, -5.0, 0.0])
    ranges = ds_twr_range(tof, (zero, zero, zero), ppm_a, ppm_t, RADIO)
    assert np.all(np.abs(ranges - 7.010) < 0.005)  # 15.65 ps stamps: ~5 mm
    # single-sided TWR on the same clocks: off by c * (ppm difference) * reply / 2
    reply = RADIO.reply_delay_s
    ss = SPEED_OF_LIGHT * ((1 + ppm_a * 1e-6) * (2 * tof + reply) - (1 + ppm_t * 1e-6) * reply) / 2
    assert np.abs(ss[0] - 7.010) > 1.0
    # timestamp errors enter: a late poll and final at the tag lengthen the range
    late = np.full(4, 0.3 / SPEED_OF_LIGHT)
    longer = ds_twr_range(tof, (late, zero, late), ppm_a, ppm_t, RADIO)
    assert np.all(longer > ranges + 0.1)


def _mapping(name: str) -> dict:
    return read_raw(resolve_scenario_path(name))


def test_uwb_scenarios_load_and_validate():
    chamber = load_scenario("uwb-chamber")
    assert chamber.access_points == () and chamber.uwb is not None
    assert [a.id for a in chamber.uwb.anchors] == ["A0"]
    room = load_scenario("uwb-room")
    assert len(room.uwb.anchors) == 6 and len(room.walls) == 3 and len(room.robot.route) == 19
    assert room.uwb.beacon_period_s == 0.3
    office = load_scenario("office-uwb")
    assert len(office.access_points) == 5 and len(office.uwb.anchors) == 7
    assert office.uwb.materials["concrete"].excess_delay_m > 0
    for change, where in (
        (lambda r: r["uwb"]["anchors"].append(dict(r["uwb"]["anchors"][0])), "uwb.anchors[1].id"),
        (lambda r: r["uwb"]["anchors"][0].update(position=[50.0, 1.0, 1.0]), "position"),
        (lambda r: r["uwb"]["materials"].update(wood={}), "uwb.materials.wood"),
        (lambda r: r["uwb"].update(radio={"warp": 1}), "uwb.radio.warp"),
        (lambda r: r["uwb"].update(beacon_period_s=0), "beacon_period_s"),
    ):
        raw = _mapping("uwb-chamber")
        change(raw)
        with pytest.raises(ConfigError, match=re.escape(where)):
            scenario_from_mapping(raw)
    raw = _mapping("uwb-chamber")
    del raw["uwb"]
    with pytest.raises(ConfigError, match="access_points"):
        scenario_from_mapping(raw)  # without UWB a scenario needs its access points


@pytest.fixture(scope="module")
def chamber(tmp_path_factory):
    out = tmp_path_factory.mktemp("uwb") / "chamber"
    summary = simulate("uwb-chamber", 3, out, duration_s=6.0)
    return summary, list(read_messages(out))


def test_chamber_recording_topics_stamps_params(chamber):
    summary, messages = chamber
    assert topics_of(summary.path) == {
        "/odom": "nav_msgs/msg/Odometry",
        "/ground_truth": "nav_msgs/msg/Odometry",
        "/ground_truth/walls": "rf_msgs/msg/WallMap",
        "/uwb/cir": "rf_msgs/msg/UwbCir",
        "/uwb/range": "rf_msgs/msg/UwbRange",
    }
    cirs = [cir_from_msg(m.msg) for m in messages if m.topic == "/uwb/cir"]
    ranges = [range_from_msg(m.msg) for m in messages if m.topic == "/uwb/range"]
    assert 18 <= len(ranges) <= 21  # a beacon every 0.3 s for 6 s
    assert [c.stamp_ns for c in cirs] == [r.stamp_ns for r in ranges]
    assert np.all(np.diff([r.stamp_ns for r in ranges]) == pytest.approx(0.3e9, abs=1e3))
    cir = cirs[0]
    assert cir.cir.shape == (ACCUMULATOR_TAPS,) and cir.sample_period_s == SAMPLE_PERIOD_S
    assert 740 < cir.first_path_index < 747 and (cir.first_path_index * 64) % 1 == 0
    r = ranges[0]
    assert (r.anchor_id, r.tag_id, r.frame_id) == ("A0", "T0", "uwb_tag")
    assert np.all(np.isnan(r.anchor_position)) and r.range_sigma_m == 0.0  # the chip's view
    assert abs(np.median([r.range_m for r in ranges]) - 7.010) < 0.05
    walls = next(m.msg for m in messages if m.topic == "/ground_truth/walls").walls
    assert len(walls) == 1 and walls[0].a ** 2 + walls[0].b ** 2 == pytest.approx(1.0)
    # the panel's line passes through its specular point 4.699 m / 4.547 m from anchor / tag
    assert walls[0].a * 4.605242 + walls[0].b * 4.013774 + walls[0].c == pytest.approx(0, abs=1e-5)
    params = yaml.safe_load((summary.path / "params.yaml").read_text())["uwb_node"]
    anchors = parse_anchors(params["ros__parameters"]["anchors"])
    assert np.allclose(anchors["A0"], [1.0, 1.0, 1.2])
    assert params["ros__parameters"]["tag_pose"][2] == 1.2


def test_same_seed_same_bytes(tmp_path):
    a = simulate("uwb-chamber", 5, tmp_path / "1" / "rec", duration_s=2.0)
    b = simulate("uwb-chamber", 5, tmp_path / "2" / "rec", duration_s=2.0)
    (fa,), (fb,) = a.path.glob("*.mcap"), b.path.glob("*.mcap")
    assert fa.read_bytes() == fb.read_bytes()


def test_cir_plot_marks_the_paths_and_refuses_pure_noise(chamber, tmp_path):
    from wais_ros.core.uwb import UwbCirSample
    from wais_ros.tools.evaluation.uwb_plots import plot_cir

    _, messages = chamber
    sample = cir_from_msg(next(m.msg for m in messages if m.topic == "/uwb/cir"))
    path = plot_cir(tmp_path / "cir.png", sample)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    noise = np.random.default_rng(0).standard_normal(ACCUMULATOR_TAPS) * (1 + 0j)
    with pytest.raises(ValueError, match="no path"):
        plot_cir(tmp_path / "noise.png", UwbCirSample(0, "A", "T", SAMPLE_PERIOD_S, noise))
