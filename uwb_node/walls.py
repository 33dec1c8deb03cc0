"""The wall mapper: walls from the reflections' excess lengths, without a floor plan.

The geometry (the UWB paper, eq. 1 and 2) and the voting that finds which reflection belongs to
which wall are ``wais_ros.core.walls`` (the graph's wall landmarks use the same). Here the
reflections of uwb_node's tracked tag are buffered (the oldest dropped) and the walls re-derived
from them every ``walls_update_period_s``: refined as data accumulates, each with its observed
extent and a stable id. Plain numpy, no rclpy.
"""

import math
from dataclasses import dataclass

import numpy as np

from wais_ros.core.config import param
from wais_ros.core.walls import MappedWall, WallVotes, reflection_points

__all__ = ["MappedWall", "WallConfig", "WallMapper"]


@dataclass
class WallConfig:
    """How walls are found (also uwb_node's parameters: ``UwbConfig`` extends it)."""

    walls_enabled: bool = param(True, "walls: map walls from the ranges' reflections")
    walls_angle_step_deg: float = param(1.0, "walls: angle bin of the voting, degrees")
    walls_offset_step_m: float = param(0.05, "walls: offset bin of the voting, metres")
    walls_max_offset_m: float = param(
        40.0, "walls: walls searched this far from the first anchor, metres"
    )
    walls_gate_m: float = param(
        0.15, "walls: a reflection is a wall's when the wall predicts its excess this closely, m"
    )
    walls_min_support: int = param(40, "walls: reflections a wall needs to be mapped")
    walls_min_fraction: float = param(
        0.10, "walls: ... and at least this fraction of the buffered ranges with reflections"
    )
    walls_max_tag_sigma_m: float = param(
        0.20, "walls: reflections are used while the tag's position sigma is below this, m"
    )
    walls_buffer: int = param(20000, "walls: reflections kept (the oldest are dropped)")
    walls_update_period_s: float = param(2.0, "walls: how often the walls are re-derived, s")


class WallMapper:
    """Reflections in (:meth:`add`), walls out (:meth:`update`); coordinates relative to
    ``origin`` (the first anchor) inside, map frame outside."""

    def __init__(self, config: WallConfig, origin: np.ndarray) -> None:
        self.config = config
        self.voting = WallVotes(
            origin,
            config.walls_angle_step_deg,
            config.walls_offset_step_m,
            config.walls_max_offset_m,
            config.walls_buffer,
        )
        self.origin = self.voting.origin
        self.walls: list[MappedWall] = []
        self._next_id = 0

    def add(
        self, anchor: np.ndarray, tag: np.ndarray, direct_m: float, excess_m: np.ndarray
    ) -> None:
        """One range's reflections: the anchor and tag (3,) and the direct path's length."""
        self.voting.add(anchor, tag, direct_m, excess_m)

    def update(self) -> list[MappedWall]:
        """Re-derive the walls from every buffered reflection (peaks, association, eq. 2)."""
        ranges = self.voting.ranges_buffered()
        least = max(self.config.walls_min_support, self.config.walls_min_fraction * ranges)
        found = self.voting.find(self.config.walls_gate_m, least)
        previous, self.walls = self.walls, []
        for f in found:
            self.walls.append(self._wall(f.theta, f.d, f.sigma, f.rows, previous))
        return self.walls

    def _wall(
        self, theta: float, d: float, sigma: float, rows: np.ndarray, previous: list[MappedWall]
    ) -> MappedWall:
        n = np.array([math.cos(theta), math.sin(theta)])
        hit, along = reflection_points(theta, d, *self.voting.relative(rows))
        lo, hi = np.percentile(hit @ along, [2.0, 98.0])
        foot = d * n + self.origin
        c = -(d + float(n @ self.origin))
        return MappedWall(
            id=self._identify(theta, c, previous),
            a=float(n[0]),
            b=float(n[1]),
            c=c,
            start=foot + lo * along,
            end=foot + hi * along,
            sigma=sigma,
            support=len(rows),
        )

    def _identify(self, theta: float, c: float, previous: list[MappedWall]) -> str:
        """The id of the previous wall this one refines (same side, within 10 deg, 0.5 m)."""
        taken = {w.id for w in self.walls}
        for wall in previous:
            if wall.id in taken:
                continue
            turn = abs(math.remainder(theta - math.atan2(wall.b, wall.a), 2.0 * math.pi))
            if turn < math.radians(10.0) and abs(wall.c - c) < 0.5:
                return wall.id
        self._next_id += 1
        return f"uwb_wall{self._next_id}"
