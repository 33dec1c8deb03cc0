"""What the graph keeps over a shift: compact per old keyframe (issue 15's memory).

After the fixed lag fills, an old keyframe must cost a few numbers in a numpy block, not a
Python object, a gtsam pose and a dict entry: the number of objects the graph reaches stays
flat while the keyframes go on. RSS over two hours is ``bench.soak``'s measure.
"""

import gc
import types
from dataclasses import replace

import gtsam
import numpy as np
import pytest

from tests.graph.world import make_world
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.keyframes import Keyframe, Keyframes
from wifi_graph_node.poses import Rows, pose_of_row, pose_row

_NOT_STATE = (type, types.ModuleType, types.FunctionType, types.BuiltinFunctionType)


def _reachable(root: object) -> int:
    """How many objects ``root`` holds (transitively; not its classes, functions, modules)."""
    seen, stack = set(), [root]
    while stack:
        o = stack.pop()
        if id(o) in seen or isinstance(o, _NOT_STATE):
            continue
        seen.add(id(o))
        stack.extend(gc.get_referents(o))
    return len(seen)


def _pose(rng: np.random.Generator) -> gtsam.Pose3:
    q = rng.normal(size=4)
    return gtsam.Pose3(gtsam.Rot3.Quaternion(*(q / np.linalg.norm(q))), rng.normal(size=3))


def test_rows_grow_by_doubling_and_give_poses_back_bit_identical():
    rng = np.random.default_rng(0)
    rows, poses = (
        Rows(12),
        [_pose(rng).compose(gtsam.Pose3.Expmap(rng.normal(size=6))) for _ in range(100)],
    )
    for p in poses:
        rows.append(pose_row(p))
    assert len(rows) == 100 and rows.view.shape == (100, 12)
    for p, row in zip(poses, rows.view, strict=True):
        back = pose_of_row(row)
        assert np.array_equal(back.matrix(), p.matrix())
        assert np.array_equal(
            back.rotation().toQuaternion().coeffs(), p.rotation().toQuaternion().coeffs()
        )


def test_keyframes_keep_rows_and_the_latest_whole():
    rng = np.random.default_rng(1)
    k = Keyframes()
    poses = [_pose(rng) for _ in range(40)]
    for i, p in enumerate(poses):
        k.append(Keyframe(i, 10 * i, p, np.eye(6) * (i + 1)))
    assert len(k) == 40 and np.array_equal(k.stamps, 10 * np.arange(40))
    assert k.last is k[-1] and k[-1].covariance[0, 0] == 40  # the next step's noise needs it
    assert k[3].covariance.size == 0 and np.array_equal(k[3].odom.matrix(), poses[3].matrix())
    assert [f.index for f in reversed(k)][:3] == [39, 38, 37]
    assert k.before(-1) is None and k.before(10).index == 1 and k.before(29).index == 2
    assert k.before(10**9).index == 39
    with pytest.raises(IndexError):
        k[40]
    with pytest.raises(ValueError, match="appended as number 40"):
        k.append(Keyframe(7, 500, poses[0], np.eye(6)))


def _drive(
    config: GraphConfig, world, checkpoints_s: list[float]
) -> tuple[WifiGraph, list[tuple[int, int]]]:
    """Feed a world as the node does; (keyframes, objects held) at each checkpoint."""
    graph, held, k = WifiGraph(config), [], 0
    t0 = world.odom[0].stamp_ns
    marks = [t0 + round(s * 1e9) for s in checkpoints_s]
    for o in world.odom:
        while k < len(world.bearings) and world.bearings[k].stamp_ns + 300_000_000 <= o.stamp_ns:
            graph.add_bearing(world.bearings[k])
            k += 1
        graph.add_odometry(o)
        if marks and o.stamp_ns >= marks[0]:
            marks.pop(0)
            gc.collect()
            held.append((graph.counters["keyframes"], _reachable(graph)))
    return graph, held


def test_an_old_keyframe_costs_no_object_once_the_lag_has_filled():
    world = make_world(seed=3, duration_s=330.0, odom_rate=10.0)
    config = GraphConfig(radio_pose=world.radio_pose, fixed_lag=30.0)
    graph, [(k1, n1), (k2, n2)] = _drive(config, world, [90.0, 320.0])
    assert k2 - k1 > 100  # keyframes went on
    # before: a Keyframe, its gtsam poses and a dict entry each (>= 3 objects a keyframe)
    assert (n2 - n1) / (k2 - k1) < 0.1, (n1, n2, k1, k2)
    # and the path still has every keyframe, the old ones as they left the window
    path = graph.path()
    assert len(path) == graph.counters["keyframes"] and all(
        np.all(np.isfinite(p.position)) for p in path
    )
    assert np.all(np.diff([p.stamp_ns for p in path]) > 0)


def test_the_path_carries_the_newest_path_max_poses():
    world = make_world(seed=3, duration_s=120.0, odom_rate=10.0)
    config = GraphConfig(radio_pose=world.radio_pose, fixed_lag=30.0, path_max_poses=0)
    whole, _ = _drive(config, world, [])
    bounded, _ = _drive(replace(config, path_max_poses=25), world, [])
    full, newest = whole.path(), bounded.path()
    assert len(full) == whole.counters["keyframes"] > 25 and len(newest) == 25
    for a, b in zip(full[-25:], newest, strict=True):
        assert a.stamp_ns == b.stamp_ns
        assert np.array_equal(a.position, b.position) and np.array_equal(
            a.orientation, b.orientation
        )
