"""The Wi-Fi graph on worlds made from geometry: accuracy, robustness, determinism, bad input."""

import dataclasses
import logging

import numpy as np
import pytest

from tests.graph.world import CORRIDOR_APS, CORRIDOR_ROUTE, feed, make_world
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.geometry import pose_matrix
from wais_ros.core.measurements import BearingMeasurement, OdometrySample
from wais_ros.tools.evaluation.trajectory import ap_errors, trajectory_errors
from wifi_graph_node.ap_map import load_ap_map, save_ap_map
from wifi_graph_node.batch import batch_optimum
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.keyframes import Keyframe
from wifi_graph_node.odometry import OdometryInput


def _graph(world, **overrides) -> WifiGraph:
    return WifiGraph(GraphConfig(radio_pose=world.radio_pose, **overrides))


@pytest.fixture(scope="module")
def office():
    return make_world(seed=2, duration_s=360.0)


@pytest.fixture(scope="module")
def office_run(office):
    g = _graph(office, batch_history=True)
    return g, feed(g, office)


def test_beats_odometry_and_finds_the_aps(office, office_run):
    g, realtime = office_run
    odom = trajectory_errors(office.odom, office.truth)
    ours = trajectory_errors(realtime, office.truth)
    smoothed = trajectory_errors(g.path(), office.truth)
    assert len(realtime) == len(office.odom)
    assert ours["ate_median_m"] < 0.5 and ours["ate_median_m"] < odom["ate_median_m"] / 3
    assert ours["orientation_median_deg"] < 2.0
    assert smoothed["ate_median_m"] <= ours["ate_median_m"] * 1.1
    aps = ap_errors(g.access_points(), office.aps)
    assert aps["ap_found"] == 1.0 and aps["ap_error_median_m"] < 1.0
    assert all(ap.n_bearings > 100 for ap in g.access_points())


def test_realtime_output_is_the_correction_applied_to_the_input(office, office_run):
    g, realtime = office_run
    last_in, last_out = office.odom[-1], realtime[-1]
    t = g.map_to_odom(last_in.stamp_ns)
    correction = pose_matrix(t.translation, t.rotation)
    expected = correction @ pose_matrix(last_in.position, last_in.orientation)
    assert last_out.stamp_ns == last_in.stamp_ns
    assert (last_out.frame_id, last_out.child_frame_id) == ("map", "base_link")
    assert np.allclose(expected[:3, 3], last_out.position, atol=1e-9)


def test_batch_optimum_is_close_to_the_smoothed_graph(office, office_run):
    g, realtime = office_run
    batch = batch_optimum(g)
    b = trajectory_errors(batch.path, office.truth)
    ours = trajectory_errors(realtime, office.truth)
    assert b["ate_median_m"] < 0.5
    assert ours["ate_median_m"] <= 1.3 * b["ate_median_m"] + 0.05
    assert len(batch.access_points) == len(office.aps)


def test_batch_starts_from_where_a_fixed_lag_left_its_keyframes():
    world = make_world(seed=3, duration_s=120.0)
    g = _graph(world, fixed_lag=20.0, batch_history=True)
    feed(g, world)
    factors, initial = g.graph_and_initial()
    start = g.current_estimate()
    keys = g.keyframe_stamps()
    assert g.counters["keyframes"] == len(keys) and all(start.exists(k) for k in keys)
    # the marginalised keyframes start where the smoother left them, not dead-reckoned
    dead_reckoned = g.current_estimate()
    horizon = max(keys.values()) - 20 * 10**9
    for key in [k for k, stamp in keys.items() if stamp < horizon]:
        dead_reckoned.update(key, initial.atPose3(key))
    assert factors.error(start) < 0.8 * factors.error(dead_reckoned)
    batch = batch_optimum(g)
    assert batch.error <= factors.error(start)
    odometry = trajectory_errors(world.odom, world.truth)["ate_median_m"]
    assert trajectory_errors(batch.path, world.truth)["ate_median_m"] < odometry


def test_a_live_graph_forgets_what_left_its_window_and_answers_the_same():
    world = make_world(seed=3, duration_s=150.0)
    graphs = {keep: _graph(world, fixed_lag=20.0, batch_history=keep) for keep in (True, False)}
    outputs = {keep: feed(g, world) for keep, g in graphs.items()}
    assert [o.position.tolist() for o in outputs[True]] == [
        o.position.tolist() for o in outputs[False]
    ]
    held = {keep: g.held() for keep, g in graphs.items()}
    assert held[False]["odometry_factors"] == 0 < held[True]["odometry_factors"]
    # ~4 bearings a second: a 20 s window plus the last 100 per AP, not the whole run
    assert held[False]["bearings"] < 0.6 * held[True]["bearings"], held
    assert held[False]["initial_values"] < 0.5 * held[True]["initial_values"], held
    fused = {keep: [a.n_bearings for a in g.access_points()] for keep, g in graphs.items()}
    assert fused[True] == fused[False]
    with pytest.raises(ValueError, match="batch_history"):
        batch_optimum(graphs[False])


def test_same_answer_whatever_the_bearing_latency():
    world = make_world(seed=3, duration_s=90.0)
    outputs = []
    for lag_ns in (50_000_000, 900_000_000):
        g = _graph(world)
        outputs.append(np.array([o.position for o in feed(g, world, lag_ns=lag_ns)]))
        assert g.counters["dropped/late_bearing"] == 0
    assert np.array_equal(outputs[0], outputs[1])


def _extent(samples: list[OdometrySample]) -> float:
    xy = np.array([s.position[:2] for s in samples])
    return float(np.sqrt(np.mean(np.sum((xy - xy.mean(axis=0)) ** 2, axis=1))))


def test_elevations_and_the_ap_height_correct_the_odometry_scale():
    # a VIO 5% long that says so in its covariance; APs 2.0-2.4 m above the radio
    world = make_world(
        seed=6, duration_s=300.0, scale_error=0.05, elevations=True, covariance="scaled"
    )
    heights = [ap.position[2] - world.radio_pose[2] for ap in world.aps]
    scale_error = {}
    for use in (True, False):
        g = _graph(world, use_elevation=use, ap_height=float(np.mean(heights)))
        feed(g, world)
        scale_error[use] = abs(_extent(g.path()) / _extent(world.truth) - 1.0)
    # azimuths alone keep the odometry's scale; elevations against the AP heights fix it
    assert scale_error[False] > 0.03, scale_error
    assert scale_error[True] < 0.4 * scale_error[False], scale_error


def test_outliers_and_a_vio_jump_in_3d_do_not_break_it():
    world = make_world(
        seed=4, duration_s=360.0, outlier_fraction=0.2, three_d=True, jump_at_s=200.0
    )
    g = _graph(world)
    ours = trajectory_errors(feed(g, world), world.truth)
    odom = trajectory_errors(world.odom, world.truth)
    assert g.counters["odometry_jumps"] == 1
    assert g.counters["dropped/bearing_outlier"] > 0.1 * len(world.bearings)
    assert ours["ate_median_m"] < 1.0 and ours["ate_median_m"] < odom["ate_median_m"] / 2


def test_whole_graph_and_dogleg_options_agree():
    world = make_world(seed=5, duration_s=150.0)
    results = {}
    for name, overrides in {
        "fixed_lag": {},
        "whole": {"fixed_lag": 0.0},
        "dogleg": {"fixed_lag": 0.0, "optimizer": "dogleg"},
    }.items():
        g = _graph(world, **overrides)
        results[name] = trajectory_errors(feed(g, world), world.truth)["ate_median_m"]
    assert max(results.values()) < 0.6, results
    assert max(results.values()) - min(results.values()) < 0.15, results


def test_bad_input_is_counted_and_does_not_corrupt_the_map():
    world = make_world(seed=6, duration_s=60.0)
    clean = _graph(world)
    expected = feed(clean, world)
    g = _graph(world)
    # bearings before any odometry: an unknown AP, and one older than the first keyframe
    early = dataclasses.replace(world.bearings[0], stamp_ns=world.odom[0].stamp_ns - 10**9)
    g.add_bearing(early)
    g.add_bearing(dataclasses.replace(world.bearings[0], aoa=float("nan")))
    out, k = [], 0
    for i, o in enumerate(world.odom):
        while k < len(world.bearings) and world.bearings[k].stamp_ns + 3 * 10**8 <= o.stamp_ns:
            g.add_bearing(world.bearings[k])
            if k == 5:
                g.add_bearing(world.bearings[k])  # duplicate
            k += 1
        if i == 100:
            assert g.add_odometry(dataclasses.replace(o, position=np.array([np.nan, 0, 0]))) is None
        corrected = g.add_odometry(o)
        out.append(corrected)
        if i in (200, 300):
            assert g.add_odometry(o) is None  # duplicate stamp
            assert g.add_odometry(dataclasses.replace(o, stamp_ns=o.stamp_ns - 10**8)) is None
    g.add_bearing(world.bearings[10])  # long past its time
    drops = g.counters.dropped()
    assert drops == {
        "bearing_before_first_keyframe": 1,
        "bad_bearing_aoa": 1,
        "duplicate_bearing": 1,
        "nan_odometry": 1,
        "duplicate_odometry_stamp": 2,
        "backwards_odometry": 2,
        "late_bearing": 1,
    } | {k: v for k, v in drops.items() if k == "bearing_outlier"}
    assert np.allclose([o.position for o in out], [o.position for o in expected], atol=1e-9)


def test_config_errors_name_the_parameter():
    for overrides, name in [
        ({"keyframe_distance": -1.0}, "keyframe_distance"),
        ({"optimizer": "levenberg"}, "optimizer"),
        ({"radio_pose": [0.0, 1.0]}, "radio_pose"),
        ({"fixed_lag": 2.0}, "fixed_lag"),
        ({"odom_sigma_floor": [0.0] * 6}, "odom_sigma_floor"),
    ]:
        with pytest.raises(ConfigError, match=name):
            WifiGraph(GraphConfig(**overrides))


@pytest.mark.parametrize(("fixed_lag", "recovery"), [(0.0, "rebuilds"), (60.0, "window_restarts")])
def test_an_indeterminant_step_is_held_back_and_the_graph_goes_on(caplog, fixed_lag, recovery):
    """The whole graph rebuilds; a fixed lag restarts from its latest keyframe, and the bearings
    still to come on the keyframes before it are dropped (not a failure at every step after)."""
    world = make_world(seed=7, duration_s=120.0)
    g = _graph(world, fixed_lag=fixed_lag)
    real_update = g._smoother.update
    failed = []

    def update_failing_once(factors, values, stamp_s, aps):
        ap_keys = [k for k in values.keys() if chr(k >> 56) == "l"]  # noqa: SIM118
        if ap_keys and set(aps) - set(ap_keys) and not failed:  # an AP starts beside others
            failed.append(stamp_s)
            real_update(factors, values, stamp_s, aps)  # iSAM2 now holds a broken step
            raise RuntimeError("Indeterminant linear system detected (injected)")
        real_update(factors, values, stamp_s, aps)

    clean = _graph(world, fixed_lag=fixed_lag)
    expected = trajectory_errors(feed(clean, world), world.truth)
    g._smoother.update = update_failing_once
    with caplog.at_level(logging.INFO, logger="wifi_graph_node"):
        ours = trajectory_errors(feed(g, world), world.truth)
    assert failed and g.counters["indeterminant_updates"] == 1
    failures = [r for r in caplog.records if "could not solve" in r.getMessage()]
    assert [r.levelno for r in failures] == [logging.WARNING]
    assert g.counters["access_points_held_back"] >= 1 and g.counters[recovery] == 1
    left = g.counters["dropped/bearing_keyframe_left_window"]
    assert (left > 0) == (fixed_lag > 0) and left < 0.02 * g.counters["bearings"]
    assert len(g.access_points()) == len(world.aps)
    assert ours["ate_median_m"] < expected["ate_median_m"] + 0.2


def _moved_map(world, g, tmp_path, offset, sigma):
    aps = g.access_points()
    moved = [dataclasses.replace(aps[0], position=aps[0].position + offset)]
    moved[0].covariance = np.eye(3) * sigma**2
    path = tmp_path / "moved.yaml"
    save_ap_map(path, moved + aps[1:], "map")
    return path, moved[0].txmac


@pytest.mark.parametrize(("offset_m", "sigma_m"), [(5.0, 10.0), (10.0, 10.0), (10.0, 0.1)])
def test_an_ap_started_far_off_converges(office, office_run, tmp_path, offset_m, sigma_m):
    """From a map whose AP is 5 or 10 m off (unsure, or wrongly sure: then re-initialised)."""
    g, _ = office_run
    path, txmac = _moved_map(office, g, tmp_path, np.array([offset_m, 0.0, 0.0]), sigma_m)
    short = make_world(seed=8, duration_s=180.0)
    g2 = _graph(short, ap_map_file=str(path))
    assert len(g2.access_points()) == len(office.aps)  # known before the first bearing
    feed(g2, short)
    moved = next(ap for ap in g2.access_points() if ap.txmac == txmac)
    truth = next(ap for ap in short.aps if ap.txmac == txmac)
    assert np.linalg.norm(moved.position[:2] - truth.position[:2]) < 1.5


def test_map_round_trip_and_reentry(office, office_run, tmp_path):
    g, _ = office_run
    path = tmp_path / "map.yaml"
    g.save_map(path)
    loaded = load_ap_map(path)
    assert [a.txmac for a in loaded] == [a.txmac for a in g.access_points()]
    assert np.allclose(loaded[0].position, g.access_points()[0].position)
    # a robot re-entering: corrected from its first bearings, no triangulation needed
    again = make_world(seed=9, duration_s=40.0, scale_error=0.03)
    g2 = _graph(again, ap_map_file=str(path))
    ours = trajectory_errors(feed(g2, again), again.truth)
    assert g2.counters["access_points_triangulated"] == 0
    assert ours["ate_median_m"] < 0.5


def test_corridor_runs():
    world = make_world(seed=10, duration_s=240.0, route=CORRIDOR_ROUTE, ap_positions=CORRIDOR_APS)
    g = _graph(world)
    realtime = feed(g, world)
    assert len(realtime) == len(world.odom)
    assert trajectory_errors(realtime, world.truth)["ate_median_m"] < 2.0


def test_bearing_only_before_odometry_is_buffered():
    g = WifiGraph(GraphConfig())
    g.add_bearing(BearingMeasurement(stamp_ns=5, txmac=b"\x01" * 6, aoa=0.1))
    assert g.counters["bearings"] == 1 and g.access_points() == []
    g.add_odometry(OdometrySample(10, np.zeros(3), np.array([0, 0, 0, 1.0])))
    g.add_odometry(OdometrySample(3 * 10**9, np.zeros(3), np.array([0, 0, 0, 1.0])))
    assert g.counters["dropped/bearing_before_first_keyframe"] == 1


def test_a_step_uses_the_message_covariance_only_when_both_ends_are_positive_definite():
    """Each keyframe's message covariance is checked as the end of one step and again as the
    start of the next (answered from memory the second time): a bad one spoils both steps."""
    counters = Counters("test")
    odometry = OdometryInput(GraphConfig(use_odom_covariance=True), counters)
    good = [np.diag(np.full(6, 0.01 * (i + 1))) for i in range(6)]
    bad = np.diag([0.05, 0.05, -1.0, 0.05, 0.05, 0.05])  # not positive definite
    covariances = [good[0], good[1], bad, good[3], good[4], good[5]]
    last = None
    paths = []
    for i, cov in enumerate(covariances):
        o = OdometrySample(
            stamp_ns=i * 10**9,
            position=np.array([float(i), 0.0, 0.0]),
            orientation=np.array([0.0, 0.0, 0.0, 1.0]),
            covariance=cov,
        )
        pose = odometry.accept(o)
        kf = Keyframe(i, o.stamp_ns, pose, np.array(o.covariance, dtype=float))
        before = counters.snapshot()
        odometry.keyframe_factors(last, kf, o, pose)
        after = counters.snapshot()
        paths += [name.split("/")[1] for name in after if after[name] != before.get(name, 0)]
        last = kf
    assert paths == [
        "message_covariance",  # 0 -> 1
        "parameter_noise",  # 1 -> 2 (bad end)
        "parameter_noise",  # 2 -> 3 (bad start)
        "message_covariance",  # 3 -> 4
        "message_covariance",  # 4 -> 5
    ]
