"""UWB ranges in the graph: surveyed and unknown anchors, bias and scale, outliers, the window."""

import gtsam
import numpy as np
import pytest
import yaml

from tests.graph.world import make_world
from tests.uwb.labyrinth import write_labyrinth
from wais_ros.core.bags.io import read_messages
from wais_ros.core.errors import ConfigError
from wais_ros.core.messages import odometry_from_msg
from wais_ros.core.uwb import UwbRangeMeasurement
from wais_ros.tools.evaluation.trajectory import trajectory_errors
from wais_ros.tools.pipeline import run_pipeline
from wifi_graph_node.batch import batch_optimum
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.multilateration import multilaterate
from wifi_graph_node.range_factors import SPEED_OF_LIGHT, range_factor, scaled_range_group

ANCHORS = {
    "A0": np.array([-2.0, -1.0, 1.5]),
    "A1": np.array([30.0, -2.0, 1.5]),
    "A2": np.array([31.0, 22.0, 1.5]),
    "A3": np.array([-3.0, 21.0, 1.5]),
}
TAG = np.array([0.2, 0.0, 0.5])


def _ranges(world, bias=0.0, scale=0.0, outliers=0.0, sigma=0.05, period_s=0.25, seed=0):
    """Ranges from the true tag (``TAG`` in base_link) to each anchor in turn."""
    rng = np.random.default_rng(seed)
    out = []
    names = sorted(ANCHORS)
    step = max(1, round(period_s * 20.0))  # the world's odometry runs at 20 Hz
    for i, s in enumerate(world.truth[::step]):
        name = names[i % len(names)]
        yaw = 2.0 * np.arctan2(s.orientation[2], s.orientation[3])
        tag = s.position + np.array(
            [np.cos(yaw) * TAG[0] - np.sin(yaw) * TAG[1], np.sin(yaw) * TAG[0], TAG[2]]
        )
        distance = float(np.linalg.norm(ANCHORS[name] - tag))
        measured = (1.0 + scale) * distance + bias + rng.normal(0.0, sigma)
        if rng.random() < outliers:
            measured += rng.uniform(2.0, 6.0)  # a reflected path, read long
        out.append(UwbRangeMeasurement(s.stamp_ns, name, "T0", measured, sigma))
    return out


def _feed(graph, world, ranges, bearings=True, lag_ns=300_000_000):
    """Odometry, and each bearing and range ``lag_ns`` after its stamp."""
    events = sorted(
        [(r.stamp_ns + lag_ns, 0, i) for i, r in enumerate(ranges)]
        + ([(b.stamp_ns + lag_ns, 1, i) for i, b in enumerate(world.bearings)] if bearings else [])
    )
    out, k = [], 0
    for o in world.odom:
        while k < len(events) and events[k][0] <= o.stamp_ns:
            _, kind, i = events[k]
            graph.add_range(ranges[i]) if kind == 0 else graph.add_bearing(world.bearings[i])
            k += 1
        corrected = graph.add_odometry(o)
        if corrected is not None:
            out.append(corrected)
    return out


def _config(world, **overrides):
    overrides.setdefault("tag_pose", [*TAG, 0.0, 0.0, 0.0])
    return GraphConfig(radio_pose=world.radio_pose, **overrides)


def _surveyed():
    return [f"{n}={p[0]},{p[1]},{p[2]}" for n, p in ANCHORS.items()]


@pytest.fixture(scope="module")
def world():
    return make_world(seed=3, duration_s=150.0, scale_error=0.03, yaw_bias_deg_per_min=4.0)


def test_surveyed_anchors_pull_the_odometry_back_and_the_bias_is_estimated(world):
    ranges = _ranges(world, bias=0.6, outliers=0.08)
    g = WifiGraph(_config(world, anchors=_surveyed(), fixed_lag=0.0))
    ours = trajectory_errors(_feed(g, world, ranges, bearings=False), world.truth)
    odometry = trajectory_errors(world.odom, world.truth)
    assert ours["ate_median_m"] < 0.15 < odometry["ate_median_m"]
    assert g.range_biases()[""] == pytest.approx(0.6, abs=0.1)
    assert g.counters["dropped/range_outlier"] > 0  # long reflected paths, gated
    for name, position in g.uwb_anchors().items():
        assert np.linalg.norm(position - ANCHORS[name]) < 0.05
    # the batch optimum takes the bias variables (scalars) too
    batch = batch_optimum(g)
    assert np.isfinite(batch.error) and len(batch.path) == g.counters["keyframes"]


def test_without_a_bias_state_the_same_ranges_fit_worse(world):
    ranges = _ranges(world, bias=0.6)
    runs = {}
    for bias in ("common", "none"):
        g = WifiGraph(_config(world, anchors=_surveyed(), fixed_lag=0.0, uwb_bias=bias))
        runs[bias] = trajectory_errors(_feed(g, world, ranges, bearings=False), world.truth)
    assert runs["common"]["ate_median_m"] < 0.5 * runs["none"]["ate_median_m"]


def test_unknown_anchors_are_multilaterated_and_then_help(world):
    ranges = _ranges(world, outliers=0.03)
    g = WifiGraph(_config(world, uwb_bias="none", uwb_anchor_height=1.0))
    ours = trajectory_errors(_feed(g, world, ranges, bearings=False), world.truth)
    odometry = trajectory_errors(world.odom, world.truth)
    assert g.counters["anchors_multilaterated"] == len(ANCHORS)
    found = g.uwb_anchors()
    assert sorted(found) == sorted(ANCHORS)
    # a map of its own (its frame only as good as the start): the anchors' geometry is right
    names = sorted(ANCHORS)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            true = np.linalg.norm(ANCHORS[a][:2] - ANCHORS[b][:2])
            assert np.linalg.norm(found[a][:2] - found[b][:2]) == pytest.approx(true, abs=0.3)
    assert ours["ate_se2_median_m"] < 0.6 * odometry["ate_se2_median_m"]


def test_a_range_scale_error_is_estimated_when_asked(world):
    ranges = _ranges(world, bias=0.1, scale=0.05)
    runs = {}
    for scale in (True, False):
        g = WifiGraph(_config(world, anchors=_surveyed(), fixed_lag=0.0, uwb_range_scale=scale))
        runs[scale] = (trajectory_errors(_feed(g, world, ranges, False), world.truth), g)
    assert runs[True][1].range_scale() == pytest.approx(0.05, abs=0.01)
    assert runs[True][0]["ate_median_m"] < runs[False][0]["ate_median_m"]
    # it started once the surveyed ranges' spread showed it, and its bias chain started again
    assert runs[True][1]._ranges.calibration.scale_started


def test_against_mapped_anchors_the_odometrys_length_observes_the_range_scale():
    """Mapped anchors are placed by the same ranges, so only the odometry gives the map a
    length to read a scale against (here exact, and the ranges 3% long)."""
    world = make_world(seed=3, duration_s=150.0, yaw_bias_deg_per_min=4.0)
    ranges = _ranges(world, bias=0.2, scale=0.03, outliers=0.03)
    runs = {}
    for scale in (True, False):
        g = WifiGraph(_config(world, uwb_anchor_height=1.0, uwb_range_scale=scale))
        runs[scale] = (trajectory_errors(_feed(g, world, ranges, False), world.truth), g)
        assert g.counters["anchors_multilaterated"] == len(ANCHORS)
    # measured: 1.4%, started after the anchors; SE(2) ATE 0.30 -> 0.24 m
    assert 0.005 < runs[True][1].range_scale() < 0.04 and runs[False][1].range_scale() == 0.0
    assert runs[True][0]["ate_se2_median_m"] < runs[False][0]["ate_se2_median_m"]


def test_ranges_spread_too_little_to_tell_a_scale_from_the_bias_leave_it_unstarted(tmp_path):
    """libRSF's Labyrinth, ranges alone to its surveyed anchors (0.2-3.4 m): a scale there
    took the track 26.6 m off (scale -1 and the bias at the mean range fit any path)."""
    bag = tmp_path / "labyrinth"
    anchors, truth = write_labyrinth(bag, wheels=False)
    tracks = {}
    for scale in (True, False):
        graph = {
            "anchors": anchors,
            "keyframe_interval": 0.25,
            "bearing_delay": 0.3,
            "fixed_lag": 0.0,
            "initial_pose_sigma": [10.0, 10.0, 0.01, 0.01, 0.01, 3.0],
            "uwb_range_scale": scale,
        }
        params = tmp_path / f"params-{scale}.yaml"
        params.write_text(yaml.safe_dump({"wifi_graph_node": {"ros__parameters": graph}}))
        run = tmp_path / f"run-{scale}"
        run_pipeline(bag, params, run, progress=False, batch=False)
        tracks[scale] = [odometry_from_msg(m.msg) for m in read_messages(run, ["/wais/odometry"])]
    assert [o.position.tolist() for o in tracks[True]] == [
        o.position.tolist() for o in tracks[False]
    ]
    assert trajectory_errors(tracks[True], truth)["ate_median_m"] < 0.4


def test_ranges_beside_bearings_and_a_fixed_lag_that_forgets(world):
    ranges = _ranges(world, bias=0.3)
    g = WifiGraph(_config(world, anchors=_surveyed(), fixed_lag=20.0))
    both = trajectory_errors(_feed(g, world, ranges), world.truth)
    wifi = trajectory_errors(_feed(WifiGraph(_config(world)), world, []), world.truth)
    assert both["ate_median_m"] < wifi["ate_median_m"]
    ranges_state = g._ranges
    kept = sum(len(a.ranges) for a in ranges_state._anchors.values())
    assert 0 < kept < g.counters["ranges"] / 3  # the window's, not the run's
    assert ranges_state.calibration.n_factors() < g.counters["keyframes"] / 3


def test_a_rebuild_keeps_the_scalar_variables(world):
    ranges = _ranges(world, bias=0.4)
    g = WifiGraph(_config(world, anchors=_surveyed(), fixed_lag=0.0))
    _feed(g, world, ranges, bearings=False)
    before = g.range_biases()[""]
    last = g._keyframes.last
    g._smoother.recover(g._parts, last.stamp_ns)
    assert g.counters["rebuilds"] == 1
    key = g._ranges.calibration.latest_key("b")
    # held in light-seconds (the unit of the pseudorange factor), reported in metres
    assert SPEED_OF_LIGHT * g._smoother.scalar(key) == pytest.approx(before, abs=0.02)


def test_no_ranges_change_nothing_of_the_wifi_answer():
    world = make_world(seed=3, duration_s=60.0)
    with_uwb = WifiGraph(_config(world, anchors=_surveyed()))
    without = WifiGraph(_config(world, use_uwb=False))
    assert [o.position.tolist() for o in _feed(with_uwb, world, [])] == [
        o.position.tolist() for o in _feed(without, world, [])
    ]


def test_bad_and_late_ranges_are_counted_drops(world):
    g = WifiGraph(_config(world))
    stamp = world.odom[0].stamp_ns
    g.add_range(UwbRangeMeasurement(stamp, "A0", "T0", float("nan")))
    g.add_range(UwbRangeMeasurement(stamp, "A0", "T0", -1.0))
    g.add_range(UwbRangeMeasurement(stamp, "", "T0", 3.0))
    for o in world.odom[:200]:
        g.add_odometry(o)
    g.add_range(UwbRangeMeasurement(world.odom[10].stamp_ns, "A0", "T0", 3.0))
    assert g.counters["dropped/bad_range"] == 3 and g.counters["dropped/late_range"] == 1
    off = WifiGraph(_config(world, use_uwb=False))
    off.add_range(UwbRangeMeasurement(stamp, "A0", "T0", 3.0))
    assert off.counters["dropped/range_with_use_uwb_off"] == 1


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"uwb_bias": "sometimes"}, "uwb_bias"),
        ({"uwb_bias": "none", "uwb_range_scale": True}, "uwb_range_scale"),
        ({"anchors": ["A0=1,2"]}, "anchors"),
        ({"tag_pose": [0.0, 0.0]}, "tag_pose"),
        ({"uwb_range_sigma": 0.0}, "uwb_range_sigma"),
        ({"uwb_bias_period": 60.0}, "uwb_bias_period"),
    ],
)
def test_bad_uwb_parameters_are_named(world, overrides, message):
    with pytest.raises(ConfigError, match=message):
        WifiGraph(_config(world, **overrides))


def test_multilateration_needs_spread_and_a_fit():
    anchor = np.array([3.0, 4.0, 2.0])
    rng = np.random.default_rng(1)
    tags = np.c_[rng.uniform(-5, 5, (30, 2)), np.zeros(30)]
    ranges = np.linalg.norm(tags - anchor, axis=1)
    assert np.allclose(multilaterate(tags, ranges, 2.0, 3.0), anchor, atol=1e-6)
    line = np.c_[np.linspace(-5, 5, 30), np.zeros(30), np.zeros(30)]
    assert multilaterate(line, np.linalg.norm(line - anchor, axis=1), 2.0, 3.0) is None
    assert multilaterate(tags, rng.uniform(1.0, 20.0, 30), 2.0, 3.0) is None


def _factor_cases():
    anchor = np.array([4.0, -3.0, 2.2])
    keys = {"x": int(gtsam.symbol("x", 1)), "u": int(gtsam.symbol("u", 0))}
    keys |= {"b": int(gtsam.symbol("b", 0)), "s": int(gtsam.symbol("s", 0))}
    for surveyed in (True, False):
        for bias, scale in ((False, False), (True, False), (True, True)):
            yield surveyed, bias, scale, anchor, keys


@pytest.mark.parametrize("case", list(_factor_cases()), ids=lambda c: str(c[:3]))
def test_every_range_factor_predicts_the_same_range_with_exact_jacobians(case):
    surveyed, bias, scale, anchor, keys = case
    body_T_tag = gtsam.Pose3(gtsam.Rot3.Yaw(0.2), np.array([0.3, -0.1, 0.5]))
    values = gtsam.Values()
    pose = gtsam.Pose3(gtsam.Rot3.Ypr(0.7, 0.02, -0.03), np.array([1.0, 2.0, 0.1]))
    values.insert(keys["x"], pose)
    values.insert(keys["u"], anchor + np.array([0.2, -0.1, 0.05]))
    values.insert(keys["b"], 0.3 / SPEED_OF_LIGHT)
    values.insert(keys["s"], 0.02)
    factor = range_factor(
        keys["x"],
        anchor if surveyed else keys["u"],
        7.0,
        gtsam.noiseModel.Isotropic.Sigma(1, 1.0),
        body_T_tag,
        keys["b"] if bias else None,
        keys["s"] if scale else None,
    )
    position = anchor if surveyed else values.atPoint3(keys["u"])
    tag = pose.transformFrom(body_T_tag.translation())
    expected = (1.02 if scale else 1.0) * np.linalg.norm(tag - position)
    expected += 0.3 if bias else 0.0
    assert factor.unwhitenedError(values)[0] == pytest.approx(expected - 7.0, abs=1e-9)
    # each key's Jacobian against central differences in its tangent space
    A, _ = factor.linearize(values).jacobian()
    column = 0
    factor_keys = list(factor.keys())
    for key in factor_keys:
        char = chr(gtsam.Symbol(key).chr())
        dim = {"x": 6, "u": 3}.get(char, 1)
        eps = 1e-6 if char != "b" else 1e-6 / SPEED_OF_LIGHT
        for j in range(dim):
            moved = []
            for sign in (1.0, -1.0):
                v = gtsam.Values(values)
                delta = np.zeros(dim)
                delta[j] = sign * eps
                if char == "x":
                    v.update(key, pose.retract(delta))
                elif char == "u":
                    v.update(key, values.atPoint3(key) + delta)
                else:
                    v.update(key, values.atDouble(key) + delta[0])
                moved.append(factor.unwhitenedError(v)[0])
            numeric = (moved[0] - moved[1]) / (2 * eps)
            assert A[0, column + j] == pytest.approx(numeric, rel=1e-5, abs=1e-5)
        column += dim
    assert column == A.shape[1]
    assert (keys["u"] in factor_keys) is not surveyed


def test_a_surveyed_anchor_is_a_constant_of_its_range_factors(world):
    """Its variable, tied to every keyframe, would sit in every separator of the Bayes tree."""
    g = WifiGraph(_config(world, anchors=_surveyed(), fixed_lag=0.0))
    _feed(g, world, _ranges(world, bias=0.2)[:400], bearings=False)
    graph, _ = g.graph_and_initial()
    anchor_keys = {a.key for a in g._ranges._anchors.values()}
    assert len(anchor_keys) == len(ANCHORS)
    on_anchors = [graph.at(i) for i in range(graph.size()) if set(graph.at(i).keys()) & anchor_keys]
    assert len(on_anchors) == len(ANCHORS)  # their priors alone
    assert all(f.size() == 1 for f in on_anchors)
    assert g.counters["ranges"] > 300


def test_a_keyframes_scaled_ranges_in_one_factor_are_the_sum_of_their_huber_factors():
    rng = np.random.default_rng(4)
    x, b, s = (int(gtsam.symbol(c, i)) for c, i in (("x", 1), ("b", 0), ("s", 0)))
    pose = gtsam.Pose3(gtsam.Rot3.Ypr(0.7, 0.02, -0.03), np.array([1.0, 2.0, 0.1]))
    values = gtsam.Values()
    values.insert(x, pose)
    values.insert(b, 0.3 / SPEED_OF_LIGHT)
    values.insert(s, 0.02)
    anchors = rng.uniform(-10.0, 10.0, (12, 3))
    tags = [gtsam.Pose3(gtsam.Rot3(), t) for t in rng.uniform(-1.0, 1.0, (12, 3))]
    sigmas = rng.uniform(0.1, 0.3, 12)
    true = [
        np.linalg.norm(pose.transformFrom(t.translation()) - a)
        for t, a in zip(tags, anchors, strict=True)
    ]
    measured = 1.02 * np.array(true) + 0.3 + rng.normal(0.0, 0.2, 12)
    measured[:3] += 3.0  # outside Huber's threshold
    rows = list(zip(anchors, measured, sigmas, tags, strict=True))
    group = scaled_range_group(x, b, s, rows, 1.345)
    huber = gtsam.noiseModel.mEstimator.Huber.Create(1.345)
    singles = [
        range_factor(x, a, m, gtsam.noiseModel.Robust.Create(huber, _sigma(sd)), t, b, s)
        for a, m, sd, t in rows
    ]
    assert group.error(values) == pytest.approx(sum(f.error(values) for f in singles), rel=1e-12)
    # the same gradient as the single factors (what a Gauss-Newton step follows)
    A, rhs = group.linearize(values).jacobian()
    gradient = sum(
        f.linearize(values).jacobian()[0].T @ f.linearize(values).jacobian()[1] for f in singles
    )
    assert np.allclose(A.T @ rhs, gradient, rtol=1e-9, atol=1e-9)


def _sigma(sigma):
    return gtsam.noiseModel.Isotropic.Sigma(1, sigma)
