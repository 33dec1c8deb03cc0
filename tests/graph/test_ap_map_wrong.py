"""A loaded AP map that is wrong is corrected by the first bearings; a right one is kept.

A wrong map drags the path towards itself when its APs enter the graph at once, and the
bearings, measured from that path, then agree with it: each loaded AP is checked against its
first bearings' rays before it enters.
"""

import dataclasses
import logging

import numpy as np
import pytest

from tests.graph.world import feed, make_world
from wifi_graph_node.ap_map import save_ap_map
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph


@pytest.fixture(scope="module")
def world():
    return make_world(seed=4, duration_s=120.0, outlier_fraction=0.2)


def _run(world, tmp_path, offsets, sigma_m):
    """A map with each AP moved by its offset (metres, x and y) and std ``sigma_m``; the
    horizontal error of each AP after the run, and the graph."""
    moved = [
        dataclasses.replace(
            ap,
            position=ap.position + np.array([dx, dy, 0.0]),
            covariance=np.eye(3) * sigma_m**2,
        )
        for ap, (dx, dy) in zip(world.aps, offsets, strict=True)
    ]
    path = tmp_path / "map.yaml"
    save_ap_map(path, moved, "map")
    g = WifiGraph(GraphConfig(radio_pose=world.radio_pose, ap_map_file=str(path)))
    feed(g, world)
    found = {ap.txmac: ap.position for ap in g.access_points()}
    errors = [np.linalg.norm(found[ap.txmac][:2] - ap.position[:2]) for ap in world.aps]
    return np.array(errors), g


def test_a_map_wrong_everywhere_is_corrected(world, tmp_path):
    """Every AP moved 10 m the same way (an unsure map, std 10 m): the path must not follow,
    and the heights, which azimuths cannot observe, stay at the height prior's std."""
    errors, g = _run(world, tmp_path, [(10.0, 0.0)] * len(world.aps), 10.0)
    assert np.median(errors) < 1.0 and errors.max() < 1.5
    heights = {ap.txmac: ap.position[2] for ap in g.access_points()}
    assert all(abs(heights[ap.txmac] - ap.position[2]) < 0.5 for ap in world.aps)


def test_one_ap_wrongly_sure_is_replaced_and_said(world, tmp_path, caplog):
    """One AP 10 m off with a map std of 0.1 m: its bearings disagree beyond both covariances."""
    offsets = [(10.0, 0.0)] + [(0.0, 0.0)] * (len(world.aps) - 1)
    with caplog.at_level(logging.WARNING, logger="wifi_graph_node.bearings"):
        errors, g = _run(world, tmp_path, offsets, 0.1)
    assert np.all(errors < 0.5)
    assert g.counters["map_aps_corrected"] == 1
    warned = [r.getMessage() for r in caplog.records if "map_aps_corrected" in r.getMessage()]
    assert len(warned) == 1 and world.aps[0].txmac.hex(":") in warned[0]


def test_a_right_map_is_kept(world, tmp_path):
    """APs at the truth, std 0.1 m: started at the map (no triangulation), and held there."""
    errors, g = _run(world, tmp_path, [(0.0, 0.0)] * len(world.aps), 0.1)
    assert np.median(errors) < 0.3 and errors.max() < 0.45
    assert g.counters["map_aps_corrected"] == 0
    assert g.counters["access_points_triangulated"] == 0
