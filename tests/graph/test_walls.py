"""Walls in the graph: the reflected-path factor's Jacobians, walls found from reflections alone
(no floor plan), on and off, and the voting's bookkeeping."""

import gtsam
import numpy as np
import pytest

from tests.graph.world import make_world
from wais_ros.core.errors import ConfigError
from wais_ros.core.uwb import UwbRangeMeasurement
from wais_ros.core.walls import GRAPH_WALL_PREFIX, WallVotes, mirror
from wais_ros.tools.evaluation.trajectory import trajectory_errors
from wais_ros.tools.evaluation.uwb import WallLine, graph_wall_errors, graph_wall_map
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.wall_factors import excess_and_jacobians, reflection_factor

#: a room (a x + b y + c = 0, (a, b) into it): south y = -1.5, west x = -1.5, north y = 5.5;
#: the east side open
WALLS = [(0.0, 1.0, 1.5), (1.0, 0.0, 1.5), (0.0, -1.0, 5.5)]
ANCHORS = {
    "A0": np.array([-0.8, -0.9, 1.5]),
    "A1": np.array([6.8, -0.7, 1.5]),
    "A2": np.array([6.6, 4.8, 1.5]),
    "A3": np.array([-0.9, 4.7, 1.5]),
}
TAG = np.array([0.1, 0.0, 0.8])
ROUTE = [(0, 0), (6, 0), (6, 4), (0, 4), (0, 0), (3, 0), (3, 4), (0, 4), (0, 0)]


def _tag(s) -> np.ndarray:
    yaw = 2.0 * np.arctan2(s.orientation[2], s.orientation[3])
    c, n = np.cos(yaw), np.sin(yaw)
    return s.position + np.array([c * TAG[0] - n * TAG[1], n * TAG[0] + c * TAG[1], TAG[2]])


def _ranges(world, seed=0, walls=WALLS, spurious=0.5):
    """Ranges to each anchor in turn, 10 a second, with each wall's first-order reflection
    (2 cm noise) and now and then one off nothing (a person, a cupboard: it makes no wall)."""
    rng = np.random.default_rng(seed)
    names, out = sorted(ANCHORS), []
    for i, s in enumerate(world.truth[::2]):
        name = names[i % len(names)]
        anchor, tag = ANCHORS[name], _tag(s)
        direct = float(np.linalg.norm(anchor - tag))
        excess = [np.linalg.norm(mirror(anchor, *w) - tag) - direct for w in walls]
        excess = list(np.array(excess) + rng.normal(0.0, 0.02, len(walls)))
        if rng.random() < spurious:
            excess.append(rng.uniform(0.3, 8.0))
        measured = direct + rng.normal(0.0, 0.03)
        out.append(
            UwbRangeMeasurement(
                s.stamp_ns, name, "T0", measured, 0.03, reflection_excess_m=np.sort(excess)
            )
        )
    return out


def _feed(graph, world, ranges, lag_ns=300_000_000):
    """Odometry, and each range ``lag_ns`` after its stamp."""
    out, k = [], 0
    for o in world.odom:
        while k < len(ranges) and ranges[k].stamp_ns + lag_ns <= o.stamp_ns:
            graph.add_range(ranges[k])
            k += 1
        corrected = graph.add_odometry(o)
        if corrected is not None:
            out.append(corrected)
    return out


def _config(world, **overrides):
    surveyed = [f"{n}={p[0]},{p[1]},{p[2]}" for n, p in ANCHORS.items()]
    overrides.setdefault("anchors", surveyed)
    return GraphConfig(radio_pose=world.radio_pose, tag_pose=[*TAG, 0.0, 0.0, 0.0], **overrides)


def _offset_error(wall, truth) -> float:
    """How far the mapped line is from the true wall, along the true normal at its foot."""
    a, b, c = truth
    foot = -c * np.array([a, b])
    return abs(wall.a * foot[0] + wall.b * foot[1] + wall.c)


@pytest.fixture(scope="module")
def world():
    return make_world(
        seed=5, duration_s=100.0, route=ROUTE, start_offset=(0.0, 0.0, 0.0), scale_error=0.03
    )


@pytest.mark.parametrize("seed", range(6))
def test_the_factors_jacobians_match_numerical_ones(seed):
    rng = np.random.default_rng(seed)
    pose = gtsam.Pose3(gtsam.Rot3.Ypr(*rng.uniform(-1.0, 1.0, 3)), rng.uniform(-3.0, 3.0, 3))
    body_T_tag = gtsam.Pose3(gtsam.Rot3(), rng.uniform(-0.5, 0.5, 3))
    wall = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-6.0, -4.0), 0.0])
    anchor = rng.uniform(-2.0, 2.0, 3)
    values = gtsam.Values()
    values.insert(1, pose)
    values.insert(2, wall)
    values.insert(3, anchor)
    noise = gtsam.noiseModel.Isotropic.Sigma(1, 1.0)
    surveyed = seed % 2 == 1  # the anchor a constant, or a variable (a mapped anchor)
    factor = reflection_factor(1, 2, anchor if surveyed else 3, 0.7, noise, body_T_tag)
    assert list(factor.keys()) == ([1, 2] if surveyed else [1, 2, 3])
    linear = factor.linearize(values)
    A = linear.jacobian()[0]  # columns in the factor's key order; unit sigma: not whitened
    analytic = [A[:, :6], A[:, 6:9], A[:, 9:]][: len(factor.keys())]
    predicted = excess_and_jacobians(pose, wall, anchor, body_T_tag)[0]
    np.testing.assert_allclose(factor.unwhitenedError(values), [predicted - 0.7])
    eps = 1e-6

    def moved(key, delta):
        v = gtsam.Values(values)
        v.update(key, pose.retract(delta) if key == 1 else values.atPoint3(key) + delta)
        return factor.unwhitenedError(v)[0]

    base = factor.unwhitenedError(values)[0]
    for key, dim, H in zip((1, 2, 3), (6, 3, 3), analytic, strict=False):
        numeric = [(moved(key, eps * np.eye(dim)[i]) - base) / eps for i in range(dim)]
        np.testing.assert_allclose(H[0], numeric, atol=2e-5)
    # the excess is eq. 1's: the mirrored anchor's path minus the direct one
    tag = pose.transformFrom(body_T_tag.translation())
    n = np.array([np.cos(wall[0]), np.sin(wall[0])])
    virtual = mirror(anchor, n[0], n[1], -wall[1])
    expected = np.linalg.norm(tag - virtual) - np.linalg.norm(tag - anchor)
    assert predicted == pytest.approx(expected, abs=1e-12)


def test_walls_are_found_from_the_reflections_alone(world):
    ranges = _ranges(world)
    g = WifiGraph(_config(world, use_uwb_walls=True))
    _feed(g, world, ranges)
    walls = g.uwb_walls()
    assert len(walls) == len(WALLS)  # the spurious reflections make none
    assert all(w.id.startswith(GRAPH_WALL_PREFIX) for w in walls)
    for truth in WALLS:
        errors = [_offset_error(w, truth) for w in walls if np.dot([w.a, w.b], truth[:2]) > 0.99]
        assert len(errors) == 1 and errors[0] < 0.05  # target 0.3 m
    for w in walls:
        assert 0.0 < w.sigma < 0.1 and w.support > 40
        assert np.linalg.norm(w.end - w.start) > 3.0  # the extent: where the reflections hit
    counters = g.counters.snapshot()
    assert counters["walls_started"] == len(WALLS)


def test_with_walls_off_the_reflections_change_nothing(world):
    ranges = _ranges(world)
    bare = [
        UwbRangeMeasurement(r.stamp_ns, r.anchor_id, r.tag_id, r.range_m, r.range_sigma_m)
        for r in ranges
    ]
    off = WifiGraph(_config(world))
    plain = WifiGraph(_config(world))
    on = WifiGraph(_config(world, use_uwb_walls=True))
    path_off, path_plain = _feed(off, world, ranges), _feed(plain, world, bare)
    path_on = _feed(on, world, ranges)
    assert off.uwb_walls() == [] and "walls_started" not in off.counters.snapshot()
    np.testing.assert_array_equal([p.position for p in path_off], [p.position for p in path_plain])
    assert len(on.uwb_walls()) == len(WALLS)
    ate_off = trajectory_errors(path_off, world.truth)["ate_median_m"]
    ate_on = trajectory_errors(path_on, world.truth)["ate_median_m"]
    assert ate_on < ate_off + 0.02  # the walls bring no harm to the track


def test_a_wall_whose_reflections_keep_missing_it_is_refitted(world):
    """The room changes halfway (the south wall 12 cm further out): once the old reflections
    have left a short window, what the fixed lag kept of them holds the wall back, its new
    reflections keep missing it, and eq. 2 refits it where they are."""
    moved = [(0.0, 1.0, 1.62), *WALLS[1:]]
    half = world.truth[len(world.truth) // 2].stamp_ns
    ranges = [r for r in _ranges(world) if r.stamp_ns < half]
    ranges += [r for r in _ranges(world, walls=moved) if r.stamp_ns >= half]
    g = WifiGraph(_config(world, use_uwb_walls=True, fixed_lag=20.0, uwb_bias_period=2.0))
    _feed(g, world, ranges)
    assert g.counters.snapshot().get("walls_refitted", 0) >= 1
    south = [w for w in g.uwb_walls() if w.b > 0.99]
    assert len(south) == 1 and _offset_error(south[0], moved[0]) < 0.03


def test_walls_and_unknown_anchors_in_one_smoother(world):
    ranges = _ranges(world, seed=1)
    g = WifiGraph(_config(world, anchors=[], use_uwb_walls=True))
    _feed(g, world, ranges)
    assert len(g.uwb_anchors()) == len(ANCHORS)
    walls = g.uwb_walls()
    assert len(walls) >= 2
    for w in walls:  # each mapped wall is a true one (the map's frame is the anchors')
        assert min(_offset_error(w, t) for t in WALLS if np.dot([w.a, w.b], t[:2]) > 0.95) < 0.3


def test_walls_need_the_ranges():
    with pytest.raises(ConfigError, match="use_uwb_walls"):
        WifiGraph(GraphConfig(use_uwb=False, use_uwb_walls=True))
    with pytest.raises(ConfigError, match="uwb_wall_gate"):
        WifiGraph(GraphConfig(use_uwb_walls=True, uwb_wall_gate=0.0))


def test_votes_taken_back_leave_the_accumulator_as_it_was():
    votes = WallVotes(np.zeros(2), 1.0, 0.05, 10.0, 100)
    rng = np.random.default_rng(0)
    rows = [
        votes.add(rng.uniform(0, 5, 3), rng.uniform(0, 5, 3), 3.0, rng.uniform(0.5, 3.0, 2))
        for _ in range(30)
    ]
    assert votes.votes.sum() > 0 and votes.ranges_buffered() == 30
    for r in rows:
        votes.remove(r)
        votes.remove(r)  # twice: no vote is taken back twice
    assert np.allclose(votes.votes, 0.0) and votes.ranges_buffered() == 0
    assert votes.find(0.15, 5) == []


def test_eval_tells_the_graphs_wall_map_from_uwb_nodes():
    line = dict(a=0.0, b=1.0, c=0.0, start=np.zeros(2), end=np.array([5.0, 0.0]))
    graphs = [WallLine(f"{GRAPH_WALL_PREFIX}1", **line)]
    assert graph_wall_map(graphs) and not graph_wall_map([WallLine("uwb_wall1", **line)])
    assert not graph_wall_map([])
    true = [WallLine("south", 0.0, 1.0, 0.2, np.array([0.0, -0.2]), np.array([5.0, -0.2]))]
    assert graph_wall_errors(graphs, true)["graph_wall_error_median_m"] == pytest.approx(0.2)
