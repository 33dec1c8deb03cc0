"""Faults in the graph (issue 15): a teleport, bearings on another clock, the robot that
floats over a wrong AP height prior, heights nobody observed, and memory over a shift.

Each test failed before its fix: the teleport and the clock went unsaid, the planar robot's
height wandered 0.16 m, the unobserved heights carried the prior's std, iSAM2's slots grew.
"""

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

from tests.graph.world import feed, make_world
from wais_ros.core.bags.io import read_messages
from wais_ros.core.config import write_params_with
from wais_ros.core.messages import aps_from_map, odometry_from_msg
from wais_ros.tools.cli.main import main
from wifi_graph_node import smoother
from wifi_graph_node.bearings import UNOBSERVED_HEIGHT_VARIANCE
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph

ROOT = Path(__file__).resolve().parents[2]


def _warnings(caplog, text):
    return [r for r in caplog.records if r.levelno == logging.WARNING and text in r.getMessage()]


def test_an_odometry_teleport_is_warned_about_once(caplog):
    world = make_world(seed=5, duration_s=40.0, jump_at_s=20.0, jump_m=(50.0, 0.0, 0.0))
    with caplog.at_level(logging.WARNING, logger="wifi_graph_node"):
        feed(WifiGraph(GraphConfig(radio_pose=world.radio_pose)), world)
    said = _warnings(caplog, "odometry jumped")
    assert len(said) == 1 and "50." in said[0].getMessage()


@pytest.mark.parametrize("stamp", [lambda s: s - 100 * 10**9, lambda s: 0])
def test_bearings_on_another_clock_are_warned_about_once(caplog, stamp):
    world = make_world(seed=5, duration_s=30.0)
    epoch = 1000 * 10**9  # the odometry on a clock far from 0, as a robot's is
    world.odom = [dataclasses.replace(o, stamp_ns=o.stamp_ns + epoch) for o in world.odom]
    world.bearings = [
        dataclasses.replace(b, stamp_ns=stamp(b.stamp_ns + epoch)) for b in world.bearings
    ]
    graph = WifiGraph(GraphConfig(radio_pose=world.radio_pose))
    for o in world.odom[:5]:
        graph.add_odometry(o)
    with caplog.at_level(logging.WARNING, logger="wifi_graph_node"):
        feed(graph, world)
    said = _warnings(caplog, "are the CSI and the odometry on one clock")
    assert len(said) == 1, [r.getMessage() for r in caplog.records]
    assert graph.counters.snapshot()["dropped/late_bearing"] > 0


@pytest.fixture(scope="module")
def level_room(tmp_path_factory):
    """The small room with its APs at the radio's height, and ap_height left at its default."""
    folder = tmp_path_factory.mktemp("level")
    text = (ROOT / "config" / "scenarios" / "small.yaml").read_text()
    text = text.replace("ap_mount_height: 2.4", "ap_mount_height: 0.3")
    (folder / "level.yaml").write_text(text.replace("2.4], channel", "0.3], channel"))
    bag = folder / "level"
    assert (
        main(["sim", "--scenario", str(folder / "level.yaml"), "--seed", "1", "--out", str(bag)])
        == 0
    )
    params = (bag / "params.yaml").read_text()
    (bag / "params.yaml").write_text(
        "\n".join(line for line in params.splitlines() if "ap_height:" not in line)
    )
    return bag


def _run(bag, out, **graph):
    params = bag / "params.yaml"
    if graph:
        params = write_params_with(params, out.with_suffix(".yaml"), "wifi_graph_node", **graph)
    assert main(["run", str(bag), "--params", str(params), "--out", str(out), "--quiet"]) == 0
    z = [odometry_from_msg(m.msg).position[2] for m in read_messages(out, ["/wais/odometry"])]
    aps = [aps_from_map(m.msg) for m in read_messages(out, ["/wais/access_points"])][-1]
    return np.abs(z), aps


def test_a_planar_robot_stays_on_its_plane_whatever_the_ap_height_prior(level_room, tmp_path):
    z, aps = _run(level_room, tmp_path / "run")
    assert len(aps) == 2
    assert np.max(z) < 0.01  # it floated 0.06 m (median), 0.16 m (max) before


def test_ap_heights_the_bearings_cannot_observe_are_reported_unknown(level_room, tmp_path):
    z, aps = _run(level_room, tmp_path / "run", use_elevation=False)
    assert np.max(z) < 0.01
    assert len(aps) == 2
    for ap in aps:  # azimuths from a level radio: the height is the prior's guess, said so
        assert ap.covariance[2, 2] == UNOBSERVED_HEIGHT_VARIANCE
        assert np.all(np.linalg.eigvalsh(ap.covariance) > 0)
        assert ap.covariance[0, 0] < 1.0  # the horizontal position is still measured


def test_a_fixed_lag_compacts_the_slots_of_removed_factors(monkeypatch):
    world = make_world(seed=8, duration_s=240.0)
    truth = {t.stamp_ns: t.position for t in world.truth}

    def run():
        graph = WifiGraph(GraphConfig(radio_pose=world.radio_pose, fixed_lag=30.0))
        errors = [np.linalg.norm(o.position - truth[o.stamp_ns]) for o in feed(graph, world)]
        return graph, np.percentile(errors, [50, 90])

    plain, expected = run()
    monkeypatch.setattr(smoother, "_COMPACT_MIN_SLOTS", 500)
    compacted, got = run()
    grown = plain._smoother._isam.getFactors().size()
    kept = compacted._smoother._isam.getFactors().size()
    assert kept < compacted._smoother._compact_at < grown / 2  # the removed factors' slots go
    # the same problem solved: as accurate (the graph's discrete choices make it not the same)
    assert np.all(got <= expected + 0.15), (got, expected)


def _solver_fails_to_read(graph, monkeypatch, after_keyframe, reads):
    """The solver's next ``reads`` pose reads raise once keyframe ``after_keyframe``'s update
    went through: a step QR solved without a word, whose estimate is indeterminate (as a
    correct loaded map with bench bearing seed 2 gave on the committed code)."""
    solver = graph._smoother
    real_update, real_pose = solver.update, solver.pose
    state = {"armed": False, "left": reads}

    def update(*args):
        real_update(*args)
        if graph.counters["keyframes"] == after_keyframe + 1 and state["left"] == reads:
            state["armed"] = True

    def pose(key):
        if state["armed"] and state["left"] > 0:
            state["left"] -= 1
            raise RuntimeError("Indeterminate linear system detected near x1 (injected)")
        return real_pose(key)

    monkeypatch.setattr(solver, "update", update)
    monkeypatch.setattr(solver, "pose", pose)
    return state


@pytest.mark.parametrize(
    ("fixed_lag", "reads", "failures"),
    [
        (0.0, 1, 0),  # the rebuild gives the estimate
        (30.0, 1, 0),  # the restarted window gives it
        (30.0, 2, 0),  # the window restarts from where iSAM2 linearised
        (0.0, 3, 1),  # no estimate even rebuilt; the next keyframe starts dead-reckoned
        (30.0, 4, 1),
    ],
)
def test_a_solver_that_gives_no_estimate_is_counted_not_a_crash(
    monkeypatch, caplog, fixed_lag, reads, failures
):
    world = make_world(seed=3, duration_s=90.0)  # 60 keyframes: APs found by the 40th
    truth = {t.stamp_ns: t.position for t in world.truth}
    config = GraphConfig(radio_pose=world.radio_pose, fixed_lag=fixed_lag)
    clean = feed(WifiGraph(config), world)
    graph = WifiGraph(config)
    state = _solver_fails_to_read(graph, monkeypatch, after_keyframe=40, reads=reads)
    corrections = []
    real_add = graph.add_odometry

    def add_odometry(o):
        keyframes = graph.counters["keyframes"]
        before = graph.map_to_odom(o.stamp_ns)
        out = real_add(o)
        if graph.counters["keyframes"] == keyframes + 1 == 41:
            corrections.append((before, graph.map_to_odom(o.stamp_ns)))
        return out

    monkeypatch.setattr(graph, "add_odometry", add_odometry)
    with caplog.at_level(logging.WARNING, logger="wifi_graph_node"):
        out = feed(graph, world)
    assert state["left"] == 0  # every injected failure was met
    assert len(out) == len(clean) == len(world.odom)
    assert all(np.isfinite(o.position).all() and np.isfinite(o.orientation).all() for o in out)
    counts = graph.counters.snapshot()
    assert counts["indeterminant_estimates"] == 1
    assert counts.get("estimate_failures", 0) == failures
    assert len(_warnings(caplog, "keeping the previous map -> odom")) == failures
    ((before, after),) = corrections
    kept = np.array_equal(before.translation, after.translation) and np.array_equal(
        before.rotation, after.rotation
    )
    assert kept == bool(failures)
    # the run goes on as well as without the failure (its last 20 s)
    late = [o.stamp_ns for o in clean[-400:]]
    err = {
        name: np.median([np.linalg.norm(o.position - truth[o.stamp_ns]) for o in run[-400:]])
        for name, run in (("clean", clean), ("failed", out))
    }
    assert late == [o.stamp_ns for o in out[-400:]]
    assert err["failed"] < err["clean"] + 0.3, err
