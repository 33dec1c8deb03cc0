"""UWB reflections as wall landmarks: the walls mapped by the graph's own smoother (issue 14).

A measurement type beside the ranges (``use_uwb_walls``, which needs ``use_uwb``): the
reflections (``reflection_excess_m``) of a few ranges per keyframe (:data:`_RANGES_PER_KEYFRAME`,
spread over its step) enter where their range does (the keyframe before its stamp, the odometry
delta to it and ``tag_pose``), once the range's anchor (``ranges``' landmark, key ``u``,
surveyed or mapped) has started.

Association by prediction: with the current estimates of the tag, the anchor and each wall, a
reflection belongs to the wall whose predicted excess (eq. 1, the virtual transmitter) is
nearest, within ``uwb_wall_gate``. It becomes a Huber-robust factor (``wall_factors``), at most
:data:`_PER_KEYFRAME` per wall and keyframe (the tag barely moves within one: more would add
cost, not information). A reflection that no wall explains votes (``wais_ros.core.walls``:
uwb_node's Hough voting over (angle, offset), with the tag and anchor where the estimate puts
them). Once a peak gathers ``uwb_wall_min_support`` of them, refined by eq. 2, a wall starts
there (key ``w``, a loose prior) with its reflections still in the window as its factors, and
they leave the vote: no floor plan, and which reflection belongs to which wall is decided by
the votes and then by the walls' own predictions. A wall is held back when its step fails (its
reflections go with it), and refitted by eq. 2 from its recent reflections, under a new key,
when they keep missing it, as APs and anchors are re-initialised.
"""

import logging
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np

from wais_ros.core.errors import ConfigError
from wais_ros.core.uwb import UwbRangeMeasurement, parse_anchors
from wais_ros.core.walls import (
    GRAPH_WALL_PREFIX,
    MappedWall,
    refine,
    reflection_points,
)
from wifi_graph_node import factors
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.keyframes import pose_key
from wifi_graph_node.landmarks import Landmark, LandmarkKind
from wifi_graph_node.measurement import GraphParts, KeyframeStep
from wifi_graph_node.poses import pose3_from_xyzrpy
from wifi_graph_node.ranges import ANCHOR_CHAR
from wifi_graph_node.wall_factors import reflection_factor
from wifi_graph_node.wall_seeds import Reflection, WallSeeds, nearest_wall

logger = logging.getLogger(__name__)

WALL_CHAR = "w"
#: ranges whose reflections a keyframe takes, and reflection factors per wall, at most (the tag
#: moves little within a keyframe: more would add cost, not information)
_RANGES_PER_KEYFRAME, _PER_KEYFRAME = 2, 2
#: std of a new wall's prior: angle (rad), offset (m); the unused third coordinate's
_START_SIGMA = (0.1, 0.3)
_UNUSED_SIGMA = 1e-3
#: a reflection this many gates from its nearest wall still counts as that wall's miss ...
_MISS_GATES = 3.0
#: ... and a wall whose last misses and hits have a median this many gates off is refitted
_REFIT_GATES = 0.5
_REFIT_WINDOW = 40
_MAX_REFITS = 3
#: ranges with reflections that may wait for odometry before the newest are dropped
_MAX_BUFFERED = 20000


@dataclass(eq=False)
class Wall(Landmark):
    """One wall: its reflections (factors), and its recent hits and misses with their misfit."""

    reflections: list[Reflection] = field(default_factory=list)
    recent: deque[tuple[Reflection, float]] = field(
        default_factory=lambda: deque(maxlen=_REFIT_WINDOW)
    )
    since_check: int = 0

    def __str__(self) -> str:
        return f"UWB wall {self.ident.decode()}"


def wall_line(position: np.ndarray) -> tuple[float, float]:
    """A wall variable's ``(theta, d)``."""
    return float(position[0]), float(position[1])


class Walls:
    """Reflections in the graph (a :class:`~wifi_graph_node.measurement.Measurement`)."""

    @staticmethod
    def landmark_kinds(config: GraphConfig) -> Sequence[LandmarkKind]:
        restart = np.diag([_START_SIGMA[0] ** 2, _START_SIGMA[1] ** 2, _UNUSED_SIGMA**2])
        return [LandmarkKind("UWB wall", WALL_CHAR, 0.05, restart)]

    def __init__(self, parts: GraphParts) -> None:
        self._parts = parts
        self.config = cfg = parts.config
        self.kind = next(k for k in parts.landmarks.kinds() if k.char == WALL_CHAR)
        self._anchor_kind = next(k for k in parts.landmarks.kinds() if k.char == ANCHOR_CHAR)
        self._surveyed = parse_anchors(list(cfg.anchors))  # constants in the factors
        try:
            self._tag = pose3_from_xyzrpy(cfg.tag_pose)
        except ValueError as exc:
            raise ConfigError(f"parameter 'tag_pose': {exc}") from None
        self._noise = gtsam.noiseModel.Robust.Create(
            gtsam.noiseModel.mEstimator.Huber.Create(cfg.uwb_huber_k),
            gtsam.noiseModel.Isotropic.Sigma(1, cfg.uwb_wall_sigma),
        )
        self._walls: list[Wall] = []
        self._buffer: list[UwbRangeMeasurement] = []
        self._cut_ns: int | None = None
        self._seeds = WallSeeds(cfg.uwb_wall_gate, cfg.uwb_wall_min_support)
        self._next_id = 0

    # ------------------------------------------------------------------------------ inputs

    def add(self, r: UwbRangeMeasurement) -> None:
        """Buffer a range's reflections until odometry has passed its stamp."""
        excess = np.asarray(r.reflection_excess_m, dtype=np.float64).reshape(-1)
        if not np.any(np.isfinite(excess) & (excess > 0)) or not r.anchor_id:
            return
        if self._cut_ns is not None and r.stamp_ns <= self._cut_ns:
            self._parts.counters.drop("late_reflections")
            return
        if len(self._buffer) >= _MAX_BUFFERED:
            self._parts.counters.drop("reflection_buffer_full")
            return
        self._buffer.append(r)

    # ------------------------------------------------------------------------------ outputs

    def walls(self) -> list[MappedWall]:
        """The started walls the solver holds, in ``map``, with their observed extents."""
        out = []
        for w in self._walls:
            if w.key is None or not self._parts.smoother.has(w.key) or not w.reflections:
                continue
            theta, d = wall_line(self._parts.estimates.point(w.key))
            n, tags = np.array([math.cos(theta), math.sin(theta)]), self._tags(w)
            anchors = np.array([r.anchor for r in w.reflections])
            hit, along = reflection_points(theta, d, anchors, tags)
            lo, hi = np.percentile(hit @ along, [2.0, 98.0])
            out.append(
                MappedWall(
                    id=w.ident.decode(),
                    a=float(n[0]),
                    b=float(n[1]),
                    c=-d,
                    start=d * n + lo * along,
                    end=d * n + hi * along,
                    sigma=self._offset_sigma(w),
                    support=len(w.reflections),
                )
            )
        return out

    def _offset_sigma(self, wall: Wall) -> float:
        assert wall.key is not None and wall.prior is not None
        try:
            return math.sqrt(float(self._parts.smoother.marginal(wall.key)[1, 1]))
        except RuntimeError:
            self._parts.counters.count("marginal_fallbacks/wall")
            return math.sqrt(float(wall.prior[1][1, 1]))

    # ------------------------------------------------------------------------------ the graph

    def factors_for_keyframe(self, step: KeyframeStep) -> tuple[list[Any], list[Landmark]]:
        """Factors of the reflections whose time has come, and the walls they started."""
        self._cut_ns = step.cut_ns
        ready = sorted(
            (r for r in self._buffer if r.stamp_ns <= step.cut_ns),
            key=lambda r: (r.stamp_ns, r.anchor_id),
        )
        self._buffer = [r for r in self._buffer if r.stamp_ns > step.cut_ns]
        new: list[Any] = []
        lines = {
            w: wall_line(self._position(w.key, step)) for w in self._walls if w.key is not None
        }
        taken: dict[Wall, int] = {}
        unexplained: list[Reflection] = []
        stride = max(1, math.ceil(len(ready) / _RANGES_PER_KEYFRAME))
        for i, r in enumerate(ready):
            if i % stride:  # a few ranges spread over the step (anchors range in turn)
                self._parts.counters.count("reflections_thinned", len(r.reflection_excess_m))
                continue
            for reflection in self._attach(r, step):
                wall, near = self._associate(reflection, lines)
                if wall is None and not near:
                    unexplained.append(reflection)
                elif wall is None:  # a wall's miss: for its refit, not a vote for a new one
                    continue
                elif taken.get(wall, 0) < _PER_KEYFRAME:
                    taken[wall] = taken.get(wall, 0) + 1
                    wall.reflections.append(reflection)
                    new.append(self._factor(wall, reflection))
                else:
                    self._parts.counters.count("reflections_thinned")
        self._seeds.vote(unexplained)
        started = self._search(step, lines, new)
        return new, started

    def factors(self) -> list[Any]:
        out = []
        for w in self._walls:
            if w.key is not None:
                out += self._wall_factors(w)
        return out

    def hold_back(self, started: Sequence[Landmark]) -> None:
        """Walls that just started are dropped with their reflections (the votes find them
        again from the reflections to come)."""
        for w in started:
            if isinstance(w, Wall):
                self._parts.landmarks.hold_back(w)
                w.reflections = []
                self._walls.remove(w)
                self._parts.counters.count("walls_held_back")

    def forget_before(self, first_in_window: int) -> None:
        for w in self._walls:
            w.reflections = [r for r in w.reflections if r.keyframe >= first_in_window]

    def oldest_needed_ns(self, cut_ns: int) -> int:
        return cut_ns

    def after_update(self, step: KeyframeStep) -> None:
        """Refit (eq. 2) a wall whose reflections keep missing it, under a new key."""
        for w in self._walls:
            if w.key is None or w.since_check < _REFIT_WINDOW or w.reinits >= _MAX_REFITS:
                continue
            w.since_check = 0
            miss = float(np.median([m for _, m in w.recent]))
            if miss < _REFIT_GATES * self.config.uwb_wall_gate:
                continue
            recent = [r for r, _ in w.recent]
            theta, d = wall_line(self._parts.estimates.point(w.key))
            tags, anchors = np.array([r.tag for r in recent]), np.array([r.anchor for r in recent])
            excess = np.array([r.excess_m for r in recent])
            direct = np.linalg.norm(tags - anchors, axis=1)
            theta, d, _ = refine(theta, d, anchors, tags, direct, excess)
            logger.warning("%s misses its reflections by %.2f m; refitted", w, miss)
            w.recent.clear()
            self._parts.estimates.keep(self._parts.smoother.estimate())
            self._parts.landmarks.reinitialise(w, np.array([theta, d, 0.0]))
            self._parts.counters.count("walls_refitted")
            self._parts.smoother.restart_landmark(self._parts, w, self._window_factors(w))

    # ------------------------------------------------------------------------------ walls

    def _position(self, key: int | None, step: KeyframeStep) -> np.ndarray:
        """A landmark's estimate (this step's initial value if it starts now)."""
        assert key is not None
        if step.values.exists(key):
            return np.asarray(step.values.atPoint3(key), dtype=np.float64)
        return self._parts.estimates.point(key)

    def _attach(self, r: UwbRangeMeasurement, step: KeyframeStep) -> list[Reflection]:
        """A range's reflections at its keyframe (none, counted, when that cannot be)."""
        parts = self._parts
        anchor = self._anchor(r.anchor_id)
        if anchor is None:
            parts.counters.drop("reflections_before_their_anchor")
            return []
        kf = parts.keyframes.before(r.stamp_ns)
        odom_at = parts.odometry.pose_at(r.stamp_ns)
        if (
            kf is None
            or odom_at is None
            or not parts.smoother.holds(pose_key(kf.index), step.values)
        ):
            parts.counters.drop("reflections_outside_the_window")
            return []
        in_keyframe = kf.odom.between(odom_at).compose(self._tag)
        base = step.pose if kf.index == step.keyframe.index else parts.estimates.pose(kf.index)
        tag = np.asarray(base.compose(in_keyframe).translation(), dtype=np.float64)
        position = anchor if not isinstance(anchor, int) else self._position(anchor, step)
        excess = np.asarray(r.reflection_excess_m, dtype=np.float64).reshape(-1)
        excess = excess[np.isfinite(excess) & (excess > 0)]
        return [
            Reflection(kf.index, in_keyframe, r.anchor_id, float(e), tag, position) for e in excess
        ]

    def _associate(
        self, r: Reflection, lines: dict[Wall, tuple[float, float]]
    ) -> tuple[Wall | None, bool]:
        """The wall that predicts this reflection's excess best (eq. 1), within the gate (None:
        no wall), and whether a wall came near (within :data:`_MISS_GATES` gates: its miss)."""
        gate = self.config.uwb_wall_gate
        nearest = nearest_wall(r, lines)
        if nearest is None or nearest[1] > _MISS_GATES * gate:
            return None, False
        best, miss = nearest
        best.recent.append((r, miss))
        best.since_check += 1
        return (best if miss <= gate else None), True

    def _search(
        self, step: KeyframeStep, lines: dict[Wall, tuple[float, float]], new: list[Any]
    ) -> list[Landmark]:
        """Start the walls the votes have found, with their reflections in the window."""
        seeds, misses = self._seeds.search(step.keyframe.stamp_ns, lines)
        if misses:
            self._parts.counters.drop("reflections_near_a_wall", misses)
        started: list[Landmark] = []
        for seed in seeds:
            self._next_id += 1
            wall = Wall(self.kind, f"{GRAPH_WALL_PREFIX}{self._next_id}".encode())
            self._parts.landmarks.add(wall)
            cov = np.diag([_START_SIGMA[0] ** 2, _START_SIGMA[1] ** 2, _UNUSED_SIGMA**2])
            self._parts.landmarks.start(wall, np.array([seed.theta, seed.d, 0.0]), cov, step.values)
            assert wall.key is not None and wall.prior is not None
            new.append(factors.ap_prior(wall.key, *wall.prior))
            per_keyframe: dict[int, int] = {}
            for r in seed.reflections:
                if not self._parts.smoother.holds(pose_key(r.keyframe), step.values):
                    continue
                if per_keyframe.get(r.keyframe, 0) < _PER_KEYFRAME:
                    per_keyframe[r.keyframe] = per_keyframe.get(r.keyframe, 0) + 1
                    wall.reflections.append(r)
                    new.append(self._factor(wall, r))
            self._walls.append(wall)
            started.append(wall)
            self._parts.counters.count("walls_started")
            logger.info("%s starts from %d reflections", wall, len(seed.reflections))
        return started

    # ------------------------------------------------------------------------------ factors

    def _tags(self, wall: Wall) -> np.ndarray:
        """Where the latest estimate puts the tag of each of a wall's reflections (map)."""
        estimates = self._parts.estimates
        return np.array(
            [
                estimates.pose(r.keyframe).compose(r.tag_in_keyframe).translation()
                for r in wall.reflections
            ]
        ).reshape(-1, 3)

    def _anchor(self, anchor_id: str) -> int | np.ndarray | None:
        """A surveyed anchor's position, else the key of its landmark (None until started)."""
        surveyed = self._surveyed.get(anchor_id)
        if surveyed is not None:
            return surveyed
        anchor = self._parts.landmarks.get(self._anchor_kind, anchor_id.encode())
        return None if anchor is None else anchor.key

    def _factor(self, wall: Wall, r: Reflection) -> Any:
        anchor = self._anchor(r.anchor_id)
        assert wall.key is not None and anchor is not None
        return reflection_factor(
            pose_key(r.keyframe), wall.key, anchor, r.excess_m, self._noise, r.tag_in_keyframe
        )

    def _wall_factors(self, wall: Wall) -> list[Any]:
        assert wall.key is not None and wall.prior is not None
        out = [factors.ap_prior(wall.key, *wall.prior)]
        return out + [
            self._factor(wall, r) for r in wall.reflections if self._anchor(r.anchor_id) is not None
        ]

    def _window_factors(self, wall: Wall) -> Callable[[], list[Any]]:
        """The reflection factors of a wall on variables the solver still holds (lazily)."""

        def held(r: Reflection) -> bool:
            anchor = self._anchor(r.anchor_id)
            holds = self._parts.smoother.holds
            values = gtsam.Values()
            return (
                anchor is not None
                and holds(pose_key(r.keyframe), values)
                and (not isinstance(anchor, int) or holds(anchor, values))
            )

        return lambda: [self._factor(wall, r) for r in wall.reflections if held(r)]
