"""Bearings to Wi-Fi APs: the first measurement type of the graph (the WAIS paper, 4.2-4.3).

An AP is discovered by its MAC address and waits, pending, until its first bearings triangulate
it (or, when their rays never spread, until enough of them start it at the paper's RSSI peak).
Its bearing factors then enter at each keyframe; the misfit of each new bearing is watched, and
an AP whose recent bearings keep missing it (a wrong start) is re-triangulated under a new key.
The AP map persists across runs (``ap_map_file``). A loaded AP waits for its first bearings
too: in the graph at once, a wrong map would drag the path, and the bearings measured from it
would then agree with it. Their rays keep it, fuse it or replace it (``map_aps_corrected``).
"""

import logging
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wais_ros.core.measurements import AccessPointEstimate, BearingMeasurement, elevation_tangent
from wifi_graph_node import factors
from wifi_graph_node.ap_map import against_map, load_ap_map, map_prior
from wifi_graph_node.bearing_queue import AttachedBearing, BearingQueue
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.initialisation import Rays, rssi_peak_start, triangulate
from wifi_graph_node.keyframes import pose_key
from wifi_graph_node.landmarks import Landmark, LandmarkKind
from wifi_graph_node.measurement import GraphParts, KeyframeStep

logger = logging.getLogger(__name__)

#: gtsam key character of the APs
AP_CHAR = "l"
#: a triangulated AP must be pinned down to this horizontal std (metres) before it enters
_MAX_INIT_STD = 1.5
#: horizontal std of the prior that keeps a triangulated AP determined (effectively none)
_FREE_HORIZONTAL_SIGMA = 1e3
#: a re-triangulation closer than this (m) to the current AP is no reason to restart it
_MIN_REINIT_MOVE = 2.0
#: an AP is re-initialised at most this many times
_MAX_REINITS = 3
#: the prior an AP keeps when a fixed lag restarts from its estimate (m^2: 0.5 m, 1 m high)
_RESTART_COVARIANCE = np.diag([0.25, 0.25, 1.0])
#: an AP whose height variance the bearings shrank by less than this share of the height
#: prior's has an unobserved height (azimuths from a level radio cannot see it)
_OBSERVED_HEIGHT_SHARE = 0.5
#: m^2; the height variance reported for an unobserved height: "unknown", not the prior's
UNOBSERVED_HEIGHT_VARIANCE = 100.0


@dataclass(eq=False)
class AccessPoint(Landmark):
    """One AP: its bearings (pending until it starts), and how well they fit it."""

    bearings: list[AttachedBearing] = field(default_factory=list)
    pending: list[AttachedBearing] = field(default_factory=list)
    residuals: deque[float] = field(default_factory=lambda: deque(maxlen=64))
    since_check: int = 0
    last_attempt: int = 0
    loaded_bearings: int = 0
    #: bearings forgotten once their keyframes left the fixed lag (without batch_history)
    forgotten_bearings: int = 0
    #: (position, 3x3 covariance) from a map file, until its bearings start or replace it
    map_prior: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def n_bearings(self) -> int:
        return self.loaded_bearings + self.forgotten_bearings + len(self.bearings)


def _fallback_cause(exc: RuntimeError) -> str:
    return "indeterminant_system" if "ndetermina" in str(exc) else "solver_error"


class Bearings:
    """Bearings to APs in the graph (a :class:`~wifi_graph_node.measurement.Measurement`)."""

    @staticmethod
    def landmark_kinds(config: GraphConfig) -> Sequence[LandmarkKind]:
        return [Bearings._kind(config)]

    @staticmethod
    def _kind(config: GraphConfig) -> LandmarkKind:
        return LandmarkKind("AP", AP_CHAR, config.ap_relinearize_threshold, _RESTART_COVARIANCE)

    def __init__(self, parts: GraphParts) -> None:
        self._parts = parts
        self.config = parts.config
        self.kind = next(k for k in parts.landmarks.kinds() if k.char == AP_CHAR)
        self.queue = BearingQueue(
            parts.config, parts.counters, parts.keyframes, parts.odometry, parts.radio
        )
        self._aps: dict[bytes, AccessPoint] = {}
        self._warned_causes: set[str] = set()

    # ------------------------------------------------------------------------------ inputs

    def add(self, b: BearingMeasurement) -> None:
        """Buffer a bearing until odometry has passed its stamp plus ``bearing_delay``."""
        self.queue.add(b)

    def load_map(self, path: Path) -> None:
        """Know the APs of a map file before their first bearing."""
        for ap in load_ap_map(path):
            state = AccessPoint(self.kind, ap.txmac)
            cov = np.asarray(ap.covariance, dtype=np.float64)
            cov = 0.5 * (cov + cov.T) + np.eye(3) * 0.01
            state.map_prior = (np.asarray(ap.position, dtype=np.float64), cov)
            state.loaded_bearings = ap.n_bearings
            self._register(state)
        logger.info("loaded %d APs from %s", len(self._aps), path)

    # ------------------------------------------------------------------------------ outputs

    def access_points(self) -> list[AccessPointEstimate]:
        """The current AP map: position, 3x3 covariance and bearings fused, per AP.

        An AP whose marginal cannot be computed reports its prior's covariance (counted under
        ``marginal_fallbacks/<cause>``, a warning the first time of each cause)."""
        estimate = self._parts.estimates.all()
        out = []
        for ap in self._aps.values():
            if ap.key is not None and estimate.exists(ap.key):
                position = np.asarray(estimate.atPoint3(ap.key), dtype=np.float64)
                try:
                    cov = np.asarray(self._parts.smoother.marginal(ap.key), dtype=np.float64)
                    cov = self._height_as_observed(cov)
                except RuntimeError as exc:
                    cov = ap.prior[1] if ap.prior is not None else np.eye(3)
                    self._count_fallback(ap, exc)
            elif ap.key is None and ap.map_prior is not None:
                position, cov = ap.map_prior
            else:
                continue
            out.append(AccessPointEstimate(bytes(ap.ident), position, cov, ap.n_bearings))
        return out

    def _height_as_observed(self, cov: np.ndarray) -> np.ndarray:
        """The marginal, with an unknown height where the bearings did not observe it: the
        position's z is then the ``ap_height`` prior's guess, and the map must say so rather
        than report the prior's std as if it had been measured."""
        prior = self.config.ap_height_sigma**2
        if cov[2, 2] <= (1.0 - _OBSERVED_HEIGHT_SHARE) * prior:
            return cov
        out = cov.copy()
        out[2, :2] = out[:2, 2] = 0.0
        out[2, 2] = UNOBSERVED_HEIGHT_VARIANCE
        return out

    def keys(self) -> dict[bytes, int]:
        """txmac -> graph key of every AP in the graph."""
        return {ap.ident: ap.key for ap in self._aps.values() if ap.key is not None}

    def n_held(self) -> int:
        """Bearings held in memory (what grows with a run)."""
        return sum(len(ap.bearings) for ap in self._aps.values())

    def _count_fallback(self, ap: AccessPoint, exc: RuntimeError) -> None:
        cause = _fallback_cause(exc)
        self._parts.counters.count(f"marginal_fallbacks/{cause}")
        if cause not in self._warned_causes:
            self._warned_causes.add(cause)
            logger.warning(
                "no marginal covariance for %s (%s): its prior's stands in (counted under "
                "marginal_fallbacks/%s; warned once)",
                ap,
                exc,
                cause,
            )

    # ------------------------------------------------------------------------------ the graph

    def factors_for_keyframe(self, step: KeyframeStep) -> tuple[list[Any], list[Landmark]]:
        """Factors of the bearings whose time has come, and the APs they started."""
        parts = self._parts
        new_factors: list[Any] = []
        touched: list[AccessPoint] = []
        for txmac, attached in self.queue.take(step.cut_ns):
            ap = self._aps.get(txmac)
            if ap is None:
                ap = AccessPoint(self.kind, txmac)
                self._register(ap)
                parts.counters.count("access_points_discovered")
                logger.info("new %s", ap)
            if ap.key is None:
                ap.pending.append(attached)
                if ap not in touched:
                    touched.append(ap)
                continue
            if not parts.smoother.holds(pose_key(attached.keyframe), step.values):
                # a fixed lag that restarted after a failed step holds only the latest keyframe
                parts.counters.drop("bearing_keyframe_left_window")
                continue
            world_radio = self._world_radio(attached, step.keyframe.index, step.pose)
            self._watch_residual(ap, attached, world_radio)
            self._weigh_elevation_at_estimate(ap, attached, world_radio)
            ap.bearings.append(attached)
            new_factors.append(self._bearing_factor(ap, attached))
        started = [ap for ap in touched if self._try_start(ap, step)]
        for ap in started:  # bearings on keyframes out of the window go
            ap.bearings = [
                b for b in ap.bearings if parts.smoother.holds(pose_key(b.keyframe), step.values)
            ]
            new_factors.extend(self._ap_factors(ap))
        return new_factors, list(started)

    def factors(self) -> list[Any]:
        return [f for ap in self._aps.values() if ap.key is not None for f in self._ap_factors(ap)]

    def hold_back(self, started: Sequence[Landmark]) -> None:
        """Return the APs that just started to pending until more bearings constrain them."""
        for ap in started:
            if not isinstance(ap, AccessPoint):
                continue  # another measurement type's
            self._parts.landmarks.hold_back(ap)
            ap.pending = ap.bearings + ap.pending
            ap.bearings = []
            ap.last_attempt = len(ap.pending)
            self._parts.counters.count("access_points_held_back")

    def forget_before(self, first_in_window: int) -> None:
        """An AP keeps the bearings on keyframes still in the window and the recent ones its
        re-initialisation triangulates from, nothing older."""
        recent = 4 * self.config.ap_reinit_window
        for ap in self._aps.values():
            old = len(ap.bearings) - recent
            while old > 0 and ap.bearings[0].keyframe < first_in_window:
                ap.bearings.pop(0)
                ap.forgotten_bearings += 1
                old -= 1

    def oldest_needed_ns(self, cut_ns: int) -> int:
        return self.queue.oldest_needed_ns(cut_ns)

    def after_update(self, step: KeyframeStep) -> None:
        """Re-triangulate an AP whose recent bearings keep missing it (a wrong start)."""
        cfg, parts = self.config, self._parts
        index = step.keyframe.index
        for ap in self._aps.values():
            if ap.key is None or ap.since_check < cfg.ap_reinit_window:
                continue
            ap.since_check = 0
            recent = list(ap.residuals)[-cfg.ap_reinit_window :]
            if np.median(recent) < cfg.ap_reinit_residual or ap.reinits >= _MAX_REINITS:
                continue
            pose = parts.smoother.pose(pose_key(index))
            window = ap.bearings[-4 * cfg.ap_reinit_window :]
            rays, _ = self._rays(window, index, pose)
            found = triangulate(
                rays, cfg.ap_min_bearings, cfg.ap_min_spread, cfg.ap_inlier_angle, _MAX_INIT_STD
            )
            if found is None:
                continue
            current = np.asarray(parts.smoother.point(ap.key))
            position = np.append(found.position, current[2])
            if np.linalg.norm(position[:2] - current[:2]) < _MIN_REINIT_MOVE:
                parts.counters.count("reinit_found_the_same_place")
                continue
            logger.warning(
                "%s misses its bearings by %.0f deg; re-initialised %.1f m away",
                ap,
                np.degrees(np.median(recent)),
                np.linalg.norm(position[:2] - current[:2]),
            )
            ap.residuals.clear()
            parts.estimates.keep(parts.smoother.estimate())
            parts.landmarks.reinitialise(ap, position)
            parts.counters.count("access_points_reinitialised")
            parts.smoother.restart_landmark(parts, ap, self._window_factors(ap))

    # ------------------------------------------------------------------------------ APs

    def _register(self, ap: AccessPoint) -> None:
        self._aps[ap.ident] = ap
        self._parts.landmarks.add(ap)

    def _window_factors(self, ap: AccessPoint) -> Callable[[], list[Any]]:
        """The bearing factors of an AP on keyframes the solver still holds (computed lazily:
        the whole graph rebuilds instead)."""
        has = self._parts.smoother.has
        return lambda: [
            self._bearing_factor(ap, b) for b in ap.bearings if has(pose_key(b.keyframe))
        ]

    def _watch_residual(self, ap: AccessPoint, b: AttachedBearing, world_radio: Any) -> None:
        """Keep the misfit of a bearing, to notice an AP that started in the wrong place."""
        assert ap.key is not None
        estimate = self._parts.estimates.point(ap.key)
        ap.residuals.append(abs(factors.azimuth_residual(world_radio, b.aoa, estimate)))
        ap.since_check += 1

    def _weigh_elevation_at_estimate(
        self, ap: AccessPoint, b: AttachedBearing, world_radio: Any
    ) -> None:
        """Give an elevation the std of the elevation the estimate predicts, not of the measured
        one (``BearingQuality.elevation_sigma`` goes as ``1 / elevation_tangent``): weighed at the
        measured value, elevations that noise pushed up would count more than those it pushed
        down, and shrink the map."""
        if not np.isfinite(b.elevation):
            return
        assert ap.key is not None
        local = world_radio.transformTo(self._parts.estimates.point(ap.key))
        predicted = float(np.arctan2(local[2], np.hypot(local[0], local[1])))
        b.elevation_sigma *= elevation_tangent(b.elevation) / elevation_tangent(predicted)

    def _bearing_factor(self, ap: AccessPoint, b: AttachedBearing) -> Any:
        assert ap.key is not None
        noise = factors.bearing_noise(b.sigma, self.config.huber_k, b.elevation, b.elevation_sigma)
        return factors.bearing_factor(
            pose_key(b.keyframe), ap.key, b.radio_in_keyframe, b.aoa, noise, b.elevation
        )

    def _ap_factors(self, ap: AccessPoint) -> list[Any]:
        """The prior and every bearing factor of an AP (when it starts, or on a rebuild)."""
        assert ap.key is not None and ap.prior is not None
        position, cov = ap.prior
        return [factors.ap_prior(ap.key, position, cov)] + [
            self._bearing_factor(ap, b) for b in ap.bearings
        ]

    def _world_radio(self, b: AttachedBearing, new_index: int, new_pose: Any) -> Any:
        """The radio at a bearing's stamp in ``map`` (the new keyframe at ``new_pose``)."""
        base = new_pose if b.keyframe == new_index else self._parts.estimates.pose(b.keyframe)
        return base.compose(b.radio_in_keyframe)

    def _rays(
        self, bearings: list[AttachedBearing], new_index: int, new_pose: Any
    ) -> tuple[Rays, np.ndarray]:
        poses = [self._world_radio(b, new_index, new_pose) for b in bearings]
        origins = np.array([p.translation()[:2] for p in poses])
        angles = []
        for p, b in zip(poses, bearings, strict=True):
            d = p.rotation().matrix() @ np.array([np.cos(b.aoa), np.sin(b.aoa), 0.0])
            angles.append(np.arctan2(d[1], d[0]))
        heights = np.array([p.translation()[2] for p in poses])
        sigmas = np.array([b.sigma for b in bearings])
        return Rays(origins, np.array(angles), sigmas), heights

    def _try_start(self, ap: AccessPoint, step: KeyframeStep) -> bool:
        """Give a pending AP a start (its map's, triangulated, or the RSSI peak) and a key."""
        cfg = self.config
        n = len(ap.pending)
        if n < cfg.ap_min_bearings or (n - ap.last_attempt < 4 and n < cfg.ap_fallback_bearings):
            return False
        ap.last_attempt = n
        rays, heights = self._rays(ap.pending, step.keyframe.index, step.pose)
        starter = self._map_start if ap.map_prior is not None else self._new_start
        start = starter(ap, rays, heights)
        if start is None:
            return False
        position, cov, initial = start
        self._parts.landmarks.start(ap, position, cov, step.values, initial)
        ap.bearings.extend(ap.pending)
        ap.pending = []
        return True

    def _new_start(
        self, ap: AccessPoint, rays: Rays, heights: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, None] | None:
        """Triangulated, else after ``ap_fallback_bearings`` the paper's RSSI peak."""
        cfg = self.config
        n = len(ap.pending)
        found = triangulate(
            rays, cfg.ap_min_bearings, cfg.ap_min_spread, cfg.ap_inlier_angle, _MAX_INIT_STD
        )
        if found is not None:
            height = float(np.median(heights[found.inliers])) + cfg.ap_height
            position = np.append(found.position, height)
            cov = np.diag([_FREE_HORIZONTAL_SIGMA**2] * 2 + [cfg.ap_height_sigma**2])
            self._parts.counters.count("access_points_triangulated")
        elif n >= cfg.ap_fallback_bearings:
            rssi = np.array([b.rssi for b in ap.pending])
            position = rssi_peak_start(rays, heights, rssi, cfg.ap_height)
            cov = np.diag([cfg.ap_prior_sigma**2] * 2 + [cfg.ap_height_sigma**2])
            self._parts.counters.count("access_points_started_at_rssi_peak")
        else:
            return None
        return position, cov, None

    def _map_start(
        self, ap: AccessPoint, rays: Rays, heights: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
        """A loaded AP, checked by rays from a path it has not dragged (it is not in the graph
        yet): under its map prior where they agree (:func:`~wifi_graph_node.ap_map.against_map`
        or never tell), else as a new AP (counted, warned)."""
        assert ap.map_prior is not None
        cfg = self.config
        position, cov = map_prior(*ap.map_prior, cfg.ap_map_prior_scale, cfg.ap_height_sigma)
        at, found = against_map(rays, position, cov, cfg, _MAX_INIT_STD)
        if at is not None:
            return position, cov, at
        if found is None:
            return (position, cov, None) if len(ap.pending) >= cfg.ap_fallback_bearings else None
        self._parts.counters.count("map_aps_corrected")
        distance = np.linalg.norm(found.position - position[:2])
        logger.warning("%s is %.1f m off the map (map_aps_corrected)", ap, distance)
        ap.map_prior = None
        return self._new_start(ap, rays, heights)
