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
