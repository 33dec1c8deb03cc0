"""Walls from UWB reflections, one copy for uwb_node's wall mapper and the graph's wall landmarks.

Geometry (the UWB paper, eq. 1): a wall ``n . x = d`` (``n`` a horizontal unit normal pointing
into the room) mirrors anchor ``A`` to the virtual transmitter ``V = A - 2 s_A n``, where
``s_A = n . A - d`` is the anchor's distance from the wall; a reflection off it travels
``|V - T|`` to the tag ``T``. With ``s_T`` the tag's distance and ``D = |A - T|``,
``|V - T|^2 = D^2 + 4 s_A s_T``, so a reflection of excess ``e`` says ``s_A s_T = e (e + 2 D)
/ 4``: for each wall angle exactly one offset ``d`` (both on the room's side) explains it.

Which reflection belongs to which wall is found by voting (:class:`WallVotes`, a Hough
transform): every reflection votes, for each angle of a grid, for the one offset that explains
it; a wall is a peak that many reflections from many tag positions agree on. Then, strongest
peak first, the reflections whose excess the candidate predicts within a gate are its own (each
reflection belongs to one wall at most), and eq. 2 (least squares of predicted minus measured
excess over the wall's reflections, :func:`refine`) refines its angle and offset; re-associated
once with the refined wall. A candidate keeping fewer than the least support is not a wall (an
intersection of other walls' curves). The accumulator is kept incrementally: a vote added per
reflection, taken back when the buffer drops its oldest or a reflection leaves (the graph's,
once a wall landmark owns it). Plain numpy, no rclpy.
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wais_ros.core.messages import MessageKit, header

WALL_MAP = "rf_msgs/msg/WallMap"
#: the ids of the walls the graph maps (wifi_graph_node) begin so; uwb_node's do not
GRAPH_WALL_PREFIX = "graph_wall"
#: accumulator peaks examined per search
_MAX_CANDIDATES = 50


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


@dataclass
class FoundWall:
    """A wall the voting found: ``n . x = d`` relative to the origin, and its reflections."""

    theta: float
    d: float
    sigma: float
    rows: np.ndarray


def mirror(anchor: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """Eq. 1: the virtual transmitter of ``anchor`` (x, y[, z]) behind the wall ``(a, b, c)``."""
    v = np.array(anchor, dtype=np.float64)
    s = (a * v[0] + b * v[1] + c) / (a * a + b * b)
    v[0] -= 2.0 * s * a
    v[1] -= 2.0 * s * b
    return v


def offsets(alpha: np.ndarray, beta: np.ndarray, k: np.ndarray) -> np.ndarray:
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


def refine(
    theta: float,
    d: float,
    anchor: np.ndarray,
    tag: np.ndarray,
    direct: np.ndarray,
    excess: np.ndarray,
) -> tuple[float, float, float]:
    """Eq. 2 by Gauss-Newton over the rows: ``(theta, d, sigma of d)``."""
    a, t = anchor, tag
    e = excess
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
    dof = max(len(e) - 2, 1)
    variance = float(np.sum((e - pred) ** 2)) / dof
    return theta, d, math.sqrt(max(covariance[1, 1] * variance, 0.0))


def reflection_points(
    theta: float, d: float, anchor: np.ndarray, tag: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(points, along)``: where each anchor-tag reflection meets the wall (x, y) and the wall's
    direction (its extent is where these lie along it)."""
    n = np.array([math.cos(theta), math.sin(theta)])
    along = np.array([-n[1], n[0]])
    a, t = anchor[:, :2], tag[:, :2]
    s_a, s_t = a @ n - d, t @ n - d
    virtual = a - 2.0 * s_a[:, None] * n
    hit = virtual + (s_a / (s_a + s_t))[:, None] * (t - virtual)  # where the path meets it
    return hit, along


class WallVotes:
    """Reflections in (:meth:`add`), walls found (:meth:`find`); coordinates relative to
    ``origin`` inside (the offsets stay small), the caller's frame outside."""

    def __init__(
        self,
        origin: np.ndarray,
        angle_step_deg: float,
        offset_step_m: float,
        max_offset_m: float,
        size: int,
    ) -> None:
        self.origin = np.asarray(origin, dtype=np.float64)[:2].copy()
        n_theta = round(360.0 / angle_step_deg)
        self.offset_step = offset_step_m
        self.theta = np.arange(n_theta) * (2.0 * math.pi / n_theta)
        self.normals = np.stack([np.cos(self.theta), np.sin(self.theta)], axis=1)
        self.n_offset = int(2 * max_offset_m / offset_step_m) + 1
        self.votes = np.zeros((n_theta, self.n_offset))
        self.size = size
        self.anchor = np.zeros((size, 3))
        self.tag = np.zeros((size, 3))
        self.direct = np.zeros(size)
        self.excess = np.zeros(size)
        self.range_index = np.zeros(size, dtype=np.int64)  # which range each row came from
        self.alive = np.zeros(size, dtype=bool)  # rows still voting (not dropped, not removed)
        self.count = 0  # rows added ever; row i lives at i % size
        self.ranges = 0  # ranges with reflections added ever

    def _vote(self, rows: np.ndarray, weight: float) -> None:
        a = self.anchor[rows, :2] - self.origin
        t = self.tag[rows, :2] - self.origin
        e, direct = self.excess[rows], self.direct[rows]
        k = e * (e + 2.0 * direct) / 4.0
        d = offsets(a @ self.normals.T, t @ self.normals.T, k[:, None])  # (R, n_theta)
        column = np.round(d / self.offset_step).astype(np.int64)
        column += self.n_offset // 2
        inside = (column >= 0) & (column < self.n_offset)
        angle = np.broadcast_to(np.arange(len(self.theta)), column.shape)
        flat = angle[inside] * self.n_offset + column[inside]
        np.add.at(self.votes.reshape(-1), flat, weight)

    def add(
        self, anchor: np.ndarray, tag: np.ndarray, direct_m: float, excess_m: np.ndarray
    ) -> np.ndarray:
        """One range's reflections: the anchor and tag (3,) and the direct path's length; the
        rows they took (reflections that are not finite and positive take none)."""
        excess = np.asarray(excess_m, dtype=np.float64).reshape(-1)
        excess = excess[np.isfinite(excess) & (excess > 0)]
        if excess.size == 0:
            return np.zeros(0, dtype=np.int64)
        rows = self._take(anchor, tag, direct_m, excess, self.ranges)
        self.ranges += 1
        return rows

    def add_rows(
        self, anchor: np.ndarray, tag: np.ndarray, direct_m: np.ndarray, excess_m: np.ndarray
    ) -> np.ndarray:
        """Reflections of several ranges at once (one vote for all, cheaper than one each): per
        row the anchor and tag (N, 3), the direct path and the excess (N,); the rows they took."""
        n = len(excess_m)
        rows = self._take(anchor, tag, direct_m, excess_m, self.ranges + np.arange(n))
        self.ranges += n
        return rows

    def _take(
        self, anchor: Any, tag: Any, direct: Any, excess: np.ndarray, range_index: Any
    ) -> np.ndarray:
        size, n = self.size, len(excess)
        rows = (self.count + np.arange(n)) % size
        old = rows[self.count + np.arange(n) >= size]
        old = old[self.alive[old]]
        if old.size:
            self._vote(old, -1.0)  # the oldest leave the accumulator
        self.anchor[rows], self.tag[rows] = anchor, tag
        self.direct[rows], self.excess[rows] = direct, excess
        self.range_index[rows] = range_index
        self.alive[rows] = True
        self.count += n
        self._vote(rows, 1.0)
        return rows

    def remove(self, rows: np.ndarray) -> None:
        """These rows stop voting (a wall landmark took them)."""
        rows = rows[self.alive[rows]]
        if rows.size:
            self._vote(rows, -1.0)
            self.alive[rows] = False

    def live(self) -> np.ndarray:
        """Whether each row of the buffer votes."""
        return self.alive.copy()

    def ranges_buffered(self) -> int:
        """How many ranges the voting rows came from."""
        return len(np.unique(self.range_index[self.alive]))

    def relative(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The anchors and tags of these rows relative to the origin."""
        origin = np.append(self.origin, 0.0)
        return self.anchor[rows] - origin, self.tag[rows] - origin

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

    def refine(self, theta: float, d: float, rows: np.ndarray) -> tuple[float, float, float]:
        """Eq. 2 over these rows (origin-relative ``theta, d``): ``(theta, d, sigma of d)``."""
        a, t = self.relative(rows)
        return refine(theta, d, a, t, self.direct[rows], self.excess[rows])

    def members(self, theta: float, d: float, free: np.ndarray, gate_m: float) -> np.ndarray:
        """The ``free`` rows whose excess the wall ``(theta, d)`` predicts within ``gate_m``."""
        rows = np.flatnonzero(free)
        a, t = self.relative(rows)
        pred, valid = predicted_excess(theta, d, a, t, self.direct[rows])
        return rows[valid & (np.abs(pred - self.excess[rows]) <= gate_m)]

    def find(self, gate_m: float, least: float) -> list[FoundWall]:
        """The walls of every voting row (peaks, association, eq. 2), strongest first."""
        free = self.live()
        found: list[FoundWall] = []
        votes = self.votes.copy()  # each wall's reflections leave it as the wall is found
        box = self._box(votes)
        for _ in range(_MAX_CANDIDATES):
            r, col = np.unravel_index(int(np.argmax(box)), box.shape)
            if box[r, col] < least:
                break
            theta, d = float(self.theta[r]), float((col - self.n_offset // 2) * self.offset_step)
            members = self.members(theta, d, free, gate_m)
            if len(members) >= least:
                theta, d, _ = self.refine(theta, d, members)
                members = self.members(theta, d, free, gate_m)
            if len(members) < least:  # an intersection of other curves: not a wall
                box[max(r - 2, 0) : r + 3, max(col - 3, 0) : col + 4] = 0.0
                continue
            theta, d, sigma = self.refine(theta, d, members)
            free[members] = False
            self._vote_into(votes, members, -1.0)
            box = self._box(votes)
            found.append(FoundWall(theta, d, sigma, members))
        return found


def wall_map_msg(kit: MessageKit, stamp_ns: int, frame_id: str, walls: list[MappedWall]) -> Any:
    """``rf_msgs/WallMap`` of the mapped walls."""

    def point(xy: np.ndarray) -> Any:
        return kit.new("geometry_msgs/msg/Point", x=float(xy[0]), y=float(xy[1]), z=0.0)

    items = [
        kit.new(
            "rf_msgs/msg/Wall",
            id=w.id,
            a=w.a,
            b=w.b,
            c=w.c,
            start=point(w.start),
            end=point(w.end),
            sigma=w.sigma,
        )
        for w in walls
    ]
    return kit.new(WALL_MAP, header=header(kit, stamp_ns, frame_id), walls=items)
