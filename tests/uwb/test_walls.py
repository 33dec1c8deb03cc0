"""The wall mapper: walls recovered from simulated reflections, which reflection belongs to which
wall found by voting, spurious reflections left out, refined as data accumulates."""

import numpy as np

from uwb_node.backend import wall_map_msg
from uwb_node.walls import WallConfig, WallMapper
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.walls import mirror, predicted_excess

ANCHORS = np.array([[0.8, 0.8, 1.5], [4.0, 1.0, 1.5], [7.4, 0.8, 1.5], [4.0, 5.0, 1.5]])
#: (a, b, c) with (a, b) into the room: south y = 0 and north y = 6
SOUTH, NORTH, WEST = (0.0, 1.0, 0.0), (0.0, -1.0, 6.0), (1.0, 0.0, 0.0)


def _feed(mapper: WallMapper, walls, n: int, seed: int = 0, spurious: int = 1) -> None:
    """``n`` ranges from random tag positions: each wall's reflection (3 cm noise), the tag
    where a tracker would put it (5 cm off) and ``spurious`` reflections off nothing."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        tag = np.array([rng.uniform(1.0, 7.5), rng.uniform(1.0, 5.0), 1.2])
        anchor = ANCHORS[i % len(ANCHORS)]
        direct = float(np.linalg.norm(anchor - tag))
        excess = [np.linalg.norm(mirror(anchor, *w) - tag) - direct for w in walls]
        excess = np.array(excess) + rng.normal(0.0, 0.03, len(walls))
        excess = np.append(excess, rng.uniform(0.3, 10.0, spurious))
        seen = tag + np.append(rng.normal(0.0, 0.05, 2), 0.0)
        mapper.add(anchor, seen, direct + rng.normal(0.0, 0.03), excess)


def _offset_error(found, truth) -> float:
    """Distance along the true wall's normal from its point nearest the origin to the found line."""
    a, b, c = truth
    foot = -c * np.array([a, b])
    return abs(found.a * foot[0] + found.b * foot[1] + found.c)


def test_the_virtual_transmitter_and_the_excess() -> None:
    anchor, tag = np.array([2.0, 1.0, 1.5]), np.array([[5.0, 2.0, 1.2]])
    v = mirror(anchor, *SOUTH)
    np.testing.assert_allclose(v, [2.0, -1.0, 1.5])  # eq. 1: mirrored across y = 0
    direct = np.linalg.norm(anchor - tag[0])
    excess, valid = predicted_excess(np.pi / 2, 0.0, anchor[None], tag, np.array([direct]))
    assert valid[0]
    np.testing.assert_allclose(excess[0], np.linalg.norm(v - tag[0]) - direct)
    _, behind = predicted_excess(np.pi / 2, 1.5, anchor[None], tag, np.array([direct]))
    assert not behind[0]  # the anchor is behind a wall at y = 1.5


def test_one_wall_is_recovered_from_its_reflections() -> None:
    mapper = WallMapper(WallConfig(), ANCHORS[0])
    _feed(mapper, [SOUTH], 400)
    walls = mapper.update()
    assert len(walls) == 1
    wall = walls[0]
    assert abs(wall.a**2 + wall.b**2 - 1.0) < 1e-9
    assert _offset_error(wall, SOUTH) < 0.03 and wall.b > 0.999  # the normal points into the room
    assert 0.0 < wall.sigma < 0.02
    xs = sorted([wall.start[0], wall.end[0]])
    assert xs[0] < 2.0 and xs[1] > 6.0  # the extent: where the reflections hit it


def test_reflections_are_associated_with_two_walls() -> None:
    mapper = WallMapper(WallConfig(), ANCHORS[0])
    _feed(mapper, [SOUTH, NORTH], 600, spurious=2)
    walls = mapper.update()
    assert len(walls) == 2  # the spurious reflections make no wall
    by_normal = sorted(walls, key=lambda w: w.b)
    assert _offset_error(by_normal[0], NORTH) < 0.03
    assert _offset_error(by_normal[1], SOUTH) < 0.03
    # each wall keeps about its own reflections (one per range), not the other's
    for w in walls:
        assert 0.8 * 600 < w.support <= 1.05 * 600


def test_walls_are_refined_as_data_accumulates_and_keep_their_ids() -> None:
    mapper = WallMapper(WallConfig(walls_min_support=20), ANCHORS[0])
    _feed(mapper, [SOUTH, WEST], 60, seed=1)
    early = {w.id: w for w in mapper.update()}
    _feed(mapper, [SOUTH, WEST], 900, seed=2)
    late = {w.id: w for w in mapper.update()}
    assert set(early) == set(late) and len(late) == 2
    for wid, wall in late.items():
        assert wall.sigma < early[wid].sigma
    msg = wall_map_msg(RosbagsKit(), 5, "map", list(late.values()))
    assert msg.header.frame_id == "map" and len(msg.walls) == 2
    assert {w.id for w in msg.walls} == set(late)


def test_the_buffer_forgets_the_oldest_reflections() -> None:
    mapper = WallMapper(WallConfig(walls_buffer=500), ANCHORS[0])
    _feed(mapper, [SOUTH], 400, seed=3, spurious=0)
    _feed(mapper, [NORTH], 500, seed=4, spurious=0)  # the room changed: only north is left
    walls = mapper.update()
    assert len(walls) == 1 and _offset_error(walls[0], NORTH) < 0.03
    assert np.isclose(mapper.voting.votes.sum(), 500 * len(mapper.voting.theta), rtol=0.05)
