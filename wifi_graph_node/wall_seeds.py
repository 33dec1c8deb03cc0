"""Which wall a reflection belongs to, and where new walls come from (for ``walls``).

A reflection is the wall's whose predicted excess (eq. 1: the anchor mirrored behind it) is
nearest (:func:`nearest_wall`). One that no wall explains votes (:class:`WallSeeds`, around
``wais_ros.core.walls.WallVotes``: uwb_node's voting over (angle, offset)), with the tag and the
anchor where the estimate put them; a peak many of them agree on, refined by eq. 2, is a new
wall, unless a wall already started lies there (then they were that wall's misses, and leave).
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from wais_ros.core.walls import WallVotes

#: the voting grid: angle bin (deg), offset bin and reach (m) from the first anchor, rows kept
_ANGLE_STEP_DEG, _OFFSET_STEP_M, _MAX_OFFSET_M, _VOTE_ROWS = 1.0, 0.05, 20.0, 6000
#: the walls are searched for at most this often (ns of keyframe stamps), after this many new
#: votes ...
_SEARCH_PERIOD, _MIN_NEW_VOTES = 2 * 10**9, 20
#: ... and a wall needs this fraction of the voting ranges as well as the least support
_MIN_FRACTION = 0.1
#: a wall found within this angle (rad) and offset (m) of a started one is that one's misses
_SAME_WALL = (math.radians(10.0), 0.5)

Key = TypeVar("Key")


@dataclass
class Reflection:
    """One reflection in the graph: its keyframe, the tag there at its stamp, its anchor and
    excess, and where the estimate put the tag and the anchor when it entered (map)."""

    keyframe: int
    tag_in_keyframe: Any  # gtsam.Pose3 in the keyframe's body frame
    anchor_id: str
    excess_m: float
    tag: np.ndarray
    anchor: np.ndarray


def nearest_wall(
    r: Reflection, lines: Mapping[Key, tuple[float, float]]
) -> tuple[Key, float] | None:
    """The wall (of ``lines``: wall -> ``(theta, d)`` in map) whose predicted excess is nearest
    the reflection's, and by how much it misses; None when none has the anchor and the tag on
    its room side."""
    ax, ay, tx, ty = float(r.anchor[0]), float(r.anchor[1]), float(r.tag[0]), float(r.tag[1])
    direct = math.dist(r.anchor, r.tag)
    best: tuple[Key, float] | None = None
    for wall, (theta, d) in lines.items():
        c, s = math.cos(theta), math.sin(theta)
        s_a, s_t = c * ax + s * ay - d, c * tx + s * ty - d
        if s_a <= 0.0 or s_t <= 0.0:  # the anchor or the tag behind it
            continue
        miss = abs(math.sqrt(direct * direct + 4.0 * s_a * s_t) - direct - r.excess_m)
        if best is None or miss < best[1]:
            best = wall, miss
    return best


@dataclass
class Seed:
    """A new wall: ``n . x = d`` in map (``n = (cos theta, sin theta)``), and its reflections."""

    theta: float
    d: float
    reflections: list[Reflection]


class WallSeeds:
    """The reflections no wall explains, voting for new walls."""

    def __init__(self, gate_m: float, min_support: int) -> None:
        self.gate_m, self.min_support = gate_m, min_support
        self._votes: WallVotes | None = None
        self._voters: dict[int, Reflection] = {}  # vote row -> its reflection
        self._last_search_ns: int | None = None
        self._new_votes = 0  # since the last search

    def vote(self, reflections: Sequence[Reflection]) -> None:
        """These reflections (one step's) vote."""
        if not reflections:
            return
        anchor = np.array([r.anchor for r in reflections])
        tag = np.array([r.tag for r in reflections])
        if self._votes is None:
            self._votes = WallVotes(
                anchor[0], _ANGLE_STEP_DEG, _OFFSET_STEP_M, _MAX_OFFSET_M, _VOTE_ROWS
            )
        direct = np.linalg.norm(tag - anchor, axis=1)
        excess = np.array([r.excess_m for r in reflections])
        rows = self._votes.add_rows(anchor, tag, direct, excess)
        for row, r in zip(rows, reflections, strict=True):
            self._voters[int(row)] = r  # a row the buffer reuses forgets its old reflection
        self._new_votes += len(reflections)

    def search(
        self, stamp_ns: int, walls: Mapping[Any, tuple[float, float]]
    ) -> tuple[list[Seed], int]:
        """The new walls the votes agree on (at most every :data:`_SEARCH_PERIOD`, once
        :data:`_MIN_NEW_VOTES` came), and how many reflections were the ``walls``' misses."""
        votes = self._votes
        if (
            votes is None
            or self._new_votes < _MIN_NEW_VOTES
            or (
                self._last_search_ns is not None
                and stamp_ns - self._last_search_ns < _SEARCH_PERIOD
            )
        ):
            return [], 0
        self._last_search_ns, self._new_votes = stamp_ns, 0
        least = max(self.min_support, _MIN_FRACTION * votes.ranges_buffered())
        seeds, misses = [], 0
        known = list(walls.values())
        for found in votes.find(self.gate_m, least):
            n = np.array([math.cos(found.theta), math.sin(found.theta)])
            d = found.d + float(n @ votes.origin)
            members = [self._voters.pop(int(row)) for row in found.rows]
            votes.remove(found.rows)
            if any(_same(found.theta, d, *line) for line in known):
                misses += len(members)
                continue
            seeds.append(Seed(found.theta, d, members))
            known.append((found.theta, d))
        return seeds, misses


def _same(theta: float, d: float, other_theta: float, other_d: float) -> bool:
    turn = abs(math.remainder(theta - other_theta, 2.0 * math.pi))
    return turn < _SAME_WALL[0] and abs(d - other_d) < _SAME_WALL[1]
