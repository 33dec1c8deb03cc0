"""The wall mapper: walls from the reflections' excess lengths, without a floor plan.

Geometry (the UWB paper, eq. 1): a wall ``n . x = d`` (``n`` a horizontal unit normal pointing
into the room) mirrors anchor ``A`` to the virtual transmitter ``V = A - 2 s_A n``, where
``s_A = n . A - d`` is the anchor's distance from the wall; a reflection off it travels
``|V - T|`` to the tag ``T``. With ``s_T`` the tag's distance and ``D = |A - T|``,
``|V - T|^2 = D^2 + 4 s_A s_T``, so a reflection of excess ``e`` says ``s_A s_T = e (e + 2 D)
/ 4``: for each wall angle exactly one offset ``d`` (both on the room's side) explains it.

Which reflection belongs to which wall is found by voting (a Hough transform): every
reflection votes, for each angle of a grid, for the one offset that explains it; a wall is a
peak that many reflections from many tag positions agree on. Then, strongest peak first, the
reflections whose excess the candidate predicts within ``walls_gate_m`` are its own (each
reflection belongs to one wall at most), and eq. 2 (least squares of predicted minus measured
excess over the wall's reflections) refines its angle and offset; re-associated once with the
refined wall. A candidate keeping fewer than ``walls_min_support`` reflections is not a wall
(an intersection of other walls' curves). The accumulator is kept incrementally (a vote added
per reflection, taken back when the buffer drops its oldest) and the walls re-derived from it
every ``walls_update_period_s``: refined as data accumulates. Plain numpy, no rclpy.
"""

import math
from dataclasses import dataclass

import numpy as np

from wais_ros.core.config import param

#: accumulator peaks examined per update
_MAX_CANDIDATES = 50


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


@dataclass
class MappedWall:
    """A wall ``a x + b y + c = 0`` (``a^2 + b^2 = 1``, ``(a, b)`` into the room)."""

    id: str
    a: float
    b: float
    c: float
    start: np.ndarray  # (2,) the observed extent: reflection points' first ...
    end: np.ndarray  # (2,) ... and last along the wall
    sigma: float  # 1-sigma of the offset, metres
    support: int  # reflections it explains


def mirror(anchor: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """Eq. 1: the virtual transmitter of ``anchor`` (x, y[, z]) behind the wall ``(a, b, c)``."""
    v = np.array(anchor, dtype=np.float64)
    s = (a * v[0] + b * v[1] + c) / (a * a + b * b)
    v[0] -= 2.0 * s * a
    v[1] -= 2.0 * s * b
    return v


def _offsets(alpha: np.ndarray, beta: np.ndarray, k: np.ndarray) -> np.ndarray:
    """The offset ``d`` with ``(alpha - d)(beta - d) = k``, ``d`` below both (broadcast)."""
    d: np.ndarray = 0.5 * ((alpha + beta) - np.sqrt((alpha - beta) ** 2 + 4.0 * k))
    return d


def predicted_excess(
    theta: float, d: float, anchor: np.ndarray, tag: np.ndarray, direct: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(excess, valid)``: the wall's reflection excess for each (anchor, tag, direct range)
    row; invalid where the anchor or the tag is behind the wall."""
    n = np.array([math.cos(theta), math.sin(theta)])
    s_a, s_t = anchor[:, :2] @ n - d, tag[:, :2] @ n - d
    valid = (s_a > 0) & (s_t > 0)
    product = np.maximum(s_a * s_t, 0.0)
    return np.sqrt(direct**2 + 4.0 * product) - direct, valid


class WallMapper:
    """Reflections in (:meth:`add`), walls out (:meth:`update`); coordinates relative to
    ``origin`` (the first anchor) inside, map frame outside."""

    def __init__(self, config: WallConfig, origin: np.ndarray) -> None:
        self.config = config
        self.origin = np.asarray(origin, dtype=np.float64)[:2].copy()
        n_theta = round(360.0 / config.walls_angle_step_deg)
        self.theta = np.arange(n_theta) * (2.0 * math.pi / n_theta)
        self.normals = np.stack([np.cos(self.theta), np.sin(self.theta)], axis=1)
        self.n_offset = int(2 * config.walls_max_offset_m / config.walls_offset_step_m) + 1
        self.votes = np.zeros((n_theta, self.n_offset))
        size = config.walls_buffer
        self.anchor = np.zeros((size, 3))
        self.tag = np.zeros((size, 3))
        self.direct = np.zeros(size)
        self.excess = np.zeros(size)
        self.range_index = np.zeros(size, dtype=np.int64)  # which range each row came from
        self.count = 0  # rows added ever; row i lives at i % size
        self.ranges = 0  # ranges with reflections added ever
        self.walls: list[MappedWall] = []
        self._next_id = 0

    def _vote(self, rows: np.ndarray, weight: float) -> None:
        a = self.anchor[rows, :2] - self.origin
        t = self.tag[rows, :2] - self.origin
        e, direct = self.excess[rows], self.direct[rows]
        k = e * (e + 2.0 * direct) / 4.0
        d = _offsets(a @ self.normals.T, t @ self.normals.T, k[:, None])  # (R, n_theta)
        column = np.round(d / self.config.walls_offset_step_m).astype(np.int64)
        column += self.n_offset // 2
        inside = (column >= 0) & (column < self.n_offset)
        angle = np.broadcast_to(np.arange(len(self.theta)), column.shape)
        flat = angle[inside] * self.n_offset + column[inside]
        np.add.at(self.votes.reshape(-1), flat, weight)

    def add(
        self, anchor: np.ndarray, tag: np.ndarray, direct_m: float, excess_m: np.ndarray
    ) -> None:
        """One range's reflections: the anchor and tag (3,) and the direct path's length."""
        excess = np.asarray(excess_m, dtype=np.float64).reshape(-1)
        excess = excess[np.isfinite(excess) & (excess > 0)]
        if excess.size == 0:
            return
        size = self.config.walls_buffer
        rows = (self.count + np.arange(excess.size)) % size
        old = rows[self.count + np.arange(excess.size) >= size]
        if old.size:
            self._vote(old, -1.0)  # the oldest leave the accumulator
        self.anchor[rows], self.tag[rows] = anchor, tag
        self.direct[rows], self.excess[rows] = direct_m, excess
        self.range_index[rows] = self.ranges
        self.count += excess.size
        self.ranges += 1
        self._vote(rows, 1.0)

    def _box(self, votes: np.ndarray) -> np.ndarray:
        """3x3 box sums of the accumulator (angle wraps round)."""
        rows = np.roll(votes, 1, axis=0) + votes + np.roll(votes, -1, axis=0)
        box: np.ndarray = rows.copy()
        box[:, 1:] += rows[:, :-1]
        box[:, :-1] += rows[:, 1:]
        return box

    def _vote_into(self, votes: np.ndarray, rows: np.ndarray, weight: float) -> None:
        saved, self.votes = self.votes, votes
        try:
            self._vote(rows, weight)
        finally:
            self.votes = saved

    def _refine(self, theta: float, d: float, rows: np.ndarray) -> tuple[float, float, float]:
        """Eq. 2 by Gauss-Newton over the rows: ``(theta, d, sigma of d)``."""
        a, t = (
            self.anchor[rows] - np.append(self.origin, 0.0),
            self.tag[rows] - np.append(self.origin, 0.0),
        )
        direct, e = self.direct[rows], self.excess[rows]
        covariance = np.full((2, 2), np.inf)
        for _ in range(10):
            pred, _ = predicted_excess(theta, d, a, t, direct)
            eps = 1e-6
            d_theta = (predicted_excess(theta + eps, d, a, t, direct)[0] - pred) / eps
            d_d = (predicted_excess(theta, d + eps, a, t, direct)[0] - pred) / eps
            J = np.stack([d_theta, d_d], axis=1)
            info = J.T @ J
            try:
                step = np.linalg.solve(info + 1e-9 * np.eye(2), J.T @ (e - pred))
                covariance = np.linalg.inv(info)
            except np.linalg.LinAlgError:
                break
            theta, d = theta + step[0], d + step[1]
            if abs(step[0]) < 1e-7 and abs(step[1]) < 1e-6:
                break
        pred, _ = predicted_excess(theta, d, a, t, direct)
        dof = max(len(rows) - 2, 1)
        variance = float(np.sum((e - pred) ** 2)) / dof
        return theta, d, math.sqrt(max(covariance[1, 1] * variance, 0.0))

    def _members(self, theta: float, d: float, free: np.ndarray) -> np.ndarray:
        rows = np.flatnonzero(free)
        a, t = (
            self.anchor[rows] - np.append(self.origin, 0.0),
            self.tag[rows] - np.append(self.origin, 0.0),
        )
        pred, valid = predicted_excess(theta, d, a, t, self.direct[rows])
        return rows[valid & (np.abs(pred - self.excess[rows]) <= self.config.walls_gate_m)]

    def update(self) -> list[MappedWall]:
        """Re-derive the walls from every buffered reflection (peaks, association, eq. 2)."""
        n = min(self.count, self.config.walls_buffer)
        free = np.zeros(self.config.walls_buffer, dtype=bool)
        free[:n] = True
        ranges = len(np.unique(self.range_index[:n]))
        least = max(self.config.walls_min_support, self.config.walls_min_fraction * ranges)
        found: list[tuple[float, float, float, np.ndarray]] = []
        votes = self.votes.copy()  # each wall's reflections leave it as the wall is found
        step = self.config.walls_offset_step_m
        box = self._box(votes)
        for _ in range(_MAX_CANDIDATES):
            r, col = np.unravel_index(int(np.argmax(box)), box.shape)
            if box[r, col] < least:
                break
            theta, d = float(self.theta[r]), float((col - self.n_offset // 2) * step)
            members = self._members(theta, d, free)
            if len(members) >= least:
                theta, d, _ = self._refine(theta, d, members)
                members = self._members(theta, d, free)
            if len(members) < least:  # an intersection of other curves: not a wall
                box[max(r - 2, 0) : r + 3, max(col - 3, 0) : col + 4] = 0.0
                continue
            theta, d, sigma = self._refine(theta, d, members)
            free[members] = False
            self._vote_into(votes, members, -1.0)
            box = self._box(votes)
            found.append((theta, d, sigma, members))
        previous, self.walls = self.walls, []
        for f in found:
            self.walls.append(self._wall(*f, previous))
        return self.walls

    def _wall(
        self, theta: float, d: float, sigma: float, rows: np.ndarray, previous: list[MappedWall]
    ) -> MappedWall:
        n = np.array([math.cos(theta), math.sin(theta)])
        along = np.array([-n[1], n[0]])
        a, t = self.anchor[rows, :2] - self.origin, self.tag[rows, :2] - self.origin
        s_a, s_t = a @ n - d, t @ n - d
        virtual = a - 2.0 * s_a[:, None] * n
        hit = virtual + (s_a / (s_a + s_t))[:, None] * (t - virtual)  # where the path meets it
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
