"""AP-side bearings (the robot seen from an AP's array) fused beside the robot's own bearings."""

from dataclasses import replace

import gtsam
import numpy as np
import pytest

from tests.graph.world import World, feed, make_world
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.geometry import pose_from_xyzrpy, pose_matrix
from wais_ros.core.measurements import BearingMeasurement, BearingQuality
from wais_ros.tools.evaluation.trajectory import trajectory_errors
from wifi_graph_node.ap_bearings import ARRAY_CHAR, azimuth_error
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.pairing import BearingPairer

ROBOT = bytes([0x02, 0xAA, 0, 0, 0, 1])
#: yaws of the arrays at the world's first two APs (how each AP is mounted)
YAWS = (0.4, -2.0)


def _with_ap_side(world: World, sigma_deg: float = 4.0, period_s: float = 0.5) -> World:
    """The world plus what arrays at its first two APs measure of the robot's radio: its
    azimuth in each array's frame, with noise, every ``period_s``."""
    rng = np.random.default_rng(7)
    radio = pose_from_xyzrpy(world.radio_pose)
    extra = []
    for j, (ap, yaw) in enumerate(zip(world.aps[:2], YAWS, strict=True)):
        rotation = gtsam.Rot3.Yaw(yaw).matrix()
        step = max(1, round(period_s * 20.0))  # the world's odometry runs at 20 Hz
        for sample in world.truth[10 + 3 * j :: step]:
            point = (pose_matrix(sample.position, sample.orientation) @ radio)[:3, 3]
            local = rotation.T @ (point - ap.position)
            aoa = np.arctan2(local[1], local[0]) + rng.normal(0.0, np.radians(sigma_deg))
            extra.append(
                BearingMeasurement(
                    stamp_ns=sample.stamp_ns,
                    txmac=ROBOT,
                    aoa=float(np.pi - np.mod(np.pi - aoa, 2 * np.pi)),
                    rssi=[-50],
                    sigma=np.radians(sigma_deg),
                    confidence=0.9,
                    frame_id=f"ap{j}_array",
                )
            )
    bearings = sorted(world.bearings + extra, key=lambda b: (b.stamp_ns, b.txmac))
    return replace(world, bearings=bearings)


def _arrays(world: World, quality: str, offset=(0.0, 0.0)) -> list[str]:
    out = []
    for j, (ap, yaw) in enumerate(zip(world.aps[:2], YAWS, strict=True)):
        x, y, z = ap.position + np.array([*offset, 0.0])
        place = f"{z},{yaw}" if quality == "unknown" else f"{x},{y},{z},{yaw}"
        out.append(f"ap{j}_array={quality},{place}")
    return out


def _graph(world: World, **overrides) -> WifiGraph:
    return WifiGraph(GraphConfig(radio_pose=world.radio_pose, fixed_lag=0.0, **overrides))


@pytest.fixture(scope="module")
def world() -> World:
    # odometry 3% long with a yaw drift: the robot-side bearings alone leave metres of error
    return _with_ap_side(make_world(seed=3, duration_s=240.0, scale_error=0.03))


def test_ap_side_bearings_are_fused_beside_the_robots_own(world):
    robot_only = replace(world, bearings=[b for b in world.bearings if b.txmac != ROBOT])
    alone = _graph(robot_only)
    without = trajectory_errors(feed(alone, robot_only), world.truth)
    both = _graph(world, ap_side_arrays=_arrays(world, "known"))
    ours = trajectory_errors(feed(both, world), world.truth)
    n_ap_side = sum(b.txmac == ROBOT for b in world.bearings)
    # every AP-side bearing went to its arrays (none became an AP called ROBOT), each a factor
    assert both.counters["ap_side_bearings"] == n_ap_side
    assert ROBOT not in {ap.txmac for ap in both.access_points()}
    assert len(both.access_points()) == len(alone.access_points()) == len(world.aps)
    graph, _ = both.graph_and_initial()
    robot_side, _ = alone.graph_and_initial()
    ap_side = [
        graph.at(i) for i in range(graph.size()) if isinstance(graph.at(i), gtsam.CustomFactor)
    ]
    # the robot-side graph unchanged beside them; all but the last second's are in
    assert graph.size() == robot_side.size() + len(ap_side)
    assert n_ap_side - 8 <= len(ap_side) <= n_ap_side
    assert ours["ate_median_m"] < 0.6 * without["ate_median_m"]
    assert ours["ate_median_m"] < 0.45
    # known arrays are constants: no variable of theirs in the graph
    assert both.ap_side_arrays()["ap0_array"] == pytest.approx(world.aps[0].position)


def test_an_erroneous_array_is_moved_towards_its_true_place(world):
    given = np.array([1.5, -1.2])
    g = _graph(world, ap_side_arrays=_arrays(world, "erroneous", given), ap_side_position_sigma=2.0)
    feed(g, world)
    estimated = g.ap_side_arrays()
    mapped = {ap.txmac: ap.position for ap in g.access_points()}
    for j, ap in enumerate(world.aps[:2]):
        array = estimated[f"ap{j}_array"][:2]
        assert np.linalg.norm(array - ap.position[:2]) < 0.5 * np.linalg.norm(given)
        # where the robot's own bearings map the AP it hangs at: both kinds agree
        assert np.linalg.norm(array - mapped[ap.txmac][:2]) < 0.25
    _, initial = g.graph_and_initial()
    keys = initial.keys()
    assert sum(gtsam.Symbol(k).chr() == ord(ARRAY_CHAR) for k in keys) == 2


def test_an_unknown_array_is_triangulated_from_its_bearings(world):
    g = _graph(world, ap_side_arrays=_arrays(world, "unknown"))
    feed(g, world)
    assert g.counters["ap_side_arrays_triangulated"] == 2
    mapped = {ap.txmac: ap.position for ap in g.access_points()}
    for j, ap in enumerate(world.aps[:2]):
        estimated = g.ap_side_arrays()[f"ap{j}_array"][:2]
        assert np.linalg.norm(estimated - ap.position[:2]) < 1.0
        assert np.linalg.norm(estimated - mapped[ap.txmac][:2]) < 0.25


def test_the_factor_jacobians_are_its_derivatives():
    pose = gtsam.Pose3(gtsam.Rot3.RzRyRx(0.02, -0.03, 1.1), np.array([4.0, -2.0, 0.1]))
    radio, array = np.array([0.1, 0.05, 0.4]), np.array([9.0, 3.0, 2.6])
    rotation = gtsam.Rot3.Yaw(0.7).matrix()
    jac: list[np.ndarray] = []
    e0 = azimuth_error(pose, radio, array, rotation, 0.2, jac)
    eps = 1e-6
    numeric_pose = [
        (azimuth_error(pose.retract(eps * np.eye(6)[i]), radio, array, rotation, 0.2) - e0) / eps
        for i in range(6)
    ]
    numeric_array = [
        (azimuth_error(pose, radio, array + eps * np.eye(3)[i], rotation, 0.2) - e0) / eps
        for i in range(3)
    ]
    assert jac[0].ravel() == pytest.approx(numeric_pose, abs=1e-5)
    assert jac[1].ravel() == pytest.approx(numeric_array, abs=1e-5)


@pytest.mark.parametrize(
    "entry",
    [
        "ap=known,1,2,3",  # no yaw
        "ap=roughly,1,2,3,0",  # no such quality
        "ap=unknown,1,2,3,0",  # unknown takes z and yaw only
        "=known,1,2,3,0",  # no frame
        "ap=known,1,x,3,0",
    ],
)
def test_a_bad_array_entry_is_refused_naming_it(entry):
    with pytest.raises(ConfigError, match="ap_side_arrays"):
        WifiGraph(GraphConfig(ap_side_arrays=[entry]))


def test_a_fixed_lag_keeps_only_the_window_of_ap_side_bearings(world):
    g = WifiGraph(
        GraphConfig(
            radio_pose=world.radio_pose,
            fixed_lag=30.0,
            ap_side_arrays=_arrays(world, "erroneous", (1.0, 0.5)),
        )
    )
    ours = trajectory_errors(feed(g, world), world.truth)
    kept = sum(len(a.bearings) for a in g._ap_side.arrays.values())
    assert 0 < kept < 0.3 * g.counters["ap_side_bearings"]
    assert ours["ate_median_m"] < 0.8  # the whole graph's: 0.71 m
    assert set(g.ap_side_arrays()) == {"ap0_array", "ap1_array"}


def test_two_arrays_measuring_one_stamp_pair_with_their_own_qualities():
    counters = Counters("wifi_graph_node")
    pairer = BearingPairer(0.2, 10**9, counters)
    bearings = [
        BearingMeasurement(stamp_ns=5, txmac=ROBOT, aoa=a, rssi=[-50], frame_id=f)
        for a, f in ((0.1, "ap0_array"), (0.7, "ap1_array"))
    ]
    assert pairer.add_bearing(bearings[0]) == [] and pairer.add_bearing(bearings[1]) == []
    (second,) = pairer.add_quality(5, ROBOT, BearingQuality(0.9, 0.05, 4, True), "ap1_array")
    (first,) = pairer.add_quality(5, ROBOT, BearingQuality(0.7, 0.15, 4, True), "ap0_array")
    assert (first.aoa, first.sigma) == (0.1, 0.15) and (second.aoa, second.sigma) == (0.7, 0.05)
