"""The radio channel from an access point to each antenna: direct path plus wall reflections.

Paths come from the image-source method (first order: the source mirrored in each wall; a
reflection exists where the segment from the receiver to the image meets that wall; second
order, optional: images of images, checked back wall by wall). Each path
carries its length, hence delay and arrival direction, the losses of the walls it passes
through and of the wall it reflects off, and a log-distance path loss (Friis at 1 m, exponent
``n``): ``PL(d) = 20 log10(4 pi f_c / c) + 10 n log10(d)``. The response on subcarrier ``f`` at
antenna ``m`` is the sum over paths of ``a_p exp(-j 2 pi f d_pm / c)`` with the exact distance
``d_pm`` from the (image) source to the antenna, which is the docs/FACTS.md s.3 steering convention
``exp(+j 2 pi f / c (x_m cos theta + y_m sin theta))`` in the far field.
"""

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from wais_ros.core.subcarriers import SPEED_OF_LIGHT
from wais_ros.tools.sim.floorplan import FloorPlan, crossings, mirror_points, penetration_loss_db

_EDGE = 1e-9
#: Paths this far (dB) below the strongest path of their frame are left out (1% amplitude).
DYNAMIC_RANGE_DB = 40.0


@dataclass
class Paths:
    """Propagation paths of one AP to a batch of receiver positions, flat and frame-sorted."""

    #: index of the receiver position (frame) each path belongs to, ascending
    frame: np.ndarray
    #: (V, 3) the source of each path: the AP itself, or its image in the reflecting wall
    source: np.ndarray
    #: (V,) wall losses on the path (penetrations plus the reflection), dB
    loss_db: np.ndarray
    #: (V,) number of reflections (each flips the phase: reflection coefficient -|r|)
    reflections: np.ndarray
    #: (V,) the (first) wall a path reflects off, -1 for the direct path
    wall: np.ndarray
    #: (F,) whether walls block the direct path at each receiver position (NLOS)
    nlos: np.ndarray


def _hits(
    p: np.ndarray, q: np.ndarray, wall: np.ndarray, plan: FloorPlan
) -> tuple[np.ndarray, np.ndarray]:
    """Element by element: does segment ``p[k] -> q[k]`` meet wall ``wall[k]``, and where."""
    d = q - p
    e = plan.end[wall] - plan.start[wall]
    w = plan.start[wall] - p
    denom = d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / denom
        t = (w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]) / denom
    valid = (u > _EDGE) & (u < 1 - _EDGE) & (t >= 0.0) & (t <= 1.0)
    return valid, p + np.where(valid, u, 0.0)[:, None] * d


def _legs_loss(points: list[np.ndarray], plan: FloorPlan) -> np.ndarray:
    """Penetration losses along a polyline ``points[0] -> points[1] -> ...`` (each (K, 2))."""
    legs = [penetration_loss_db(a, b, plan) for a, b in pairwise(points)]
    total: np.ndarray = sum(legs[1:], legs[0])
    return total


def propagation_paths(
    ap_position: np.ndarray, rx_xy: np.ndarray, plan: FloorPlan, order: int = 1
) -> Paths:
    """The direct path and wall reflections up to ``order`` (0, 1 or 2) to each ``rx_xy``.

    A reflection off walls ``w1`` then ``w2`` exists where the segment from the receiver to
    the AP's image in ``w1`` then ``w2`` meets ``w2`` at ``P2``, and ``P2 -> image in w1``
    meets ``w1`` at ``P1``; its length is the distance to the image.
    """
    ap = np.asarray(ap_position, dtype=np.float64)
    rx = np.asarray(rx_xy, dtype=np.float64).reshape(-1, 2)
    n_frames = len(rx)
    nlos = np.asarray(
        crossings(rx, ap[:2], plan).any(axis=-1) if plan.n_walls else np.zeros(n_frames, dtype=bool)
    )
    frames = [np.arange(n_frames)]
    sources = [np.broadcast_to(ap[:2], (n_frames, 2))]
    losses = [penetration_loss_db(rx, ap[:2], plan)]
    refl = [np.zeros(n_frames, dtype=np.int64)]
    walls = [np.full(n_frames, -1)]
    n_walls = plan.n_walls
    if order >= 1 and n_walls:
        images = mirror_points(ap[:2], plan)  # (W, 2)
        f_idx, w_idx = (g.ravel() for g in np.meshgrid(np.arange(n_frames), np.arange(n_walls)))
        valid, hit = _hits(rx[f_idx], images[w_idx], w_idx, plan)
        f_idx, w_idx, hit = f_idx[valid], w_idx[valid], hit[valid]
        frames.append(f_idx)
        sources.append(images[w_idx])
        losses.append(_legs_loss([ap[:2][None], hit, rx[f_idx]], plan) + plan.reflection_db[w_idx])
        refl.append(np.ones(len(w_idx), dtype=np.int64))
        walls.append(w_idx)
    if order >= 2 and n_walls > 1:
        images2 = np.stack([mirror_points(img, plan) for img in images])  # (W1, W2, 2)
        w1, w2 = (g.ravel() for g in np.meshgrid(np.arange(n_walls), np.arange(n_walls)))
        pair = w1 != w2
        w1, w2 = w1[pair], w2[pair]
        f_idx = np.repeat(np.arange(n_frames), len(w1))
        w1, w2 = np.tile(w1, n_frames), np.tile(w2, n_frames)
        ok2, p2 = _hits(rx[f_idx], images2[w1, w2], w2, plan)
        ok1, p1 = _hits(p2, images[w1], w1, plan)
        keep = ok2 & ok1
        f_idx, w1, w2, p1, p2 = f_idx[keep], w1[keep], w2[keep], p1[keep], p2[keep]
        frames.append(f_idx)
        sources.append(images2[w1, w2])
        loss = _legs_loss([ap[:2][None], p1, p2, rx[f_idx]], plan)
        losses.append(loss + plan.reflection_db[w1] + plan.reflection_db[w2])
        refl.append(np.full(len(w1), 2, dtype=np.int64))
        walls.append(w1)
    frame = np.concatenate(frames)
    sort = np.argsort(frame, kind="stable")
    source_xy = np.concatenate(sources)[sort]
    return Paths(
        frame=frame[sort],
        source=np.column_stack([source_xy, np.full(len(source_xy), ap[2])]),
        loss_db=np.concatenate(losses)[sort],
        reflections=np.concatenate(refl)[sort],
        wall=np.concatenate(walls)[sort],
        nlos=nlos,
    )


def free_space_loss_1m_db(freq_hz: float) -> float:
    """Friis loss at 1 m, ``20 log10(4 pi f / c)`` dB (46.8 dB at 5.21 GHz)."""
    return float(20.0 * np.log10(4.0 * np.pi * freq_hz / SPEED_OF_LIGHT))


def path_loss_db(distance_m: np.ndarray, freq_hz: float, exponent: float) -> np.ndarray:
    """Log-distance path loss referenced to Friis at 1 m."""
    d = np.maximum(np.asarray(distance_m, dtype=np.float64), 0.1)
    return free_space_loss_1m_db(freq_hz) + 10.0 * exponent * np.log10(d)


def channel_response(
    paths: Paths,
    antennas: np.ndarray,
    freqs_hz: np.ndarray,
    centre_hz: float,
    tx_power_dbm: float,
    exponent: float,
    extra_gain_db: np.ndarray | None = None,
) -> np.ndarray:
    """``(F, N, M)`` complex response in sqrt(mW): ``|H|^2`` averaged is the received power.

    ``antennas`` is ``(F, M, 3)`` (world positions of each frame's antennas); ``extra_gain_db``
    (F,) scales whole frames (shadowing).
    """
    n_frames, n_rx, _ = antennas.shape
    dist = np.linalg.norm(paths.source[:, None, :] - antennas[paths.frame], axis=-1)  # (V, M)
    gain_db = tx_power_dbm - path_loss_db(dist.mean(axis=1), centre_hz, exponent) - paths.loss_db
    if extra_gain_db is not None:
        gain_db = gain_db + extra_gain_db[paths.frame]
    # paths far below the strongest of their frame change nothing measurable: leave them out
    starts = np.flatnonzero(np.r_[True, paths.frame[1:] != paths.frame[:-1]])
    strongest = np.maximum.reduceat(gain_db, starts)
    group = np.cumsum(np.r_[True, paths.frame[1:] != paths.frame[:-1]]) - 1
    keep = gain_db >= strongest[group] - DYNAMIC_RANGE_DB
    frame, dist, gain_db = paths.frame[keep], dist[keep], gain_db[keep]
    sign = np.where(paths.reflections[keep] % 2, -1.0, 1.0)
    amp = (10.0 ** (gain_db / 20.0) * sign)[:, None, None]  # sqrt(mW)
    phase = (-2.0 * np.pi / SPEED_OF_LIGHT) * dist[:, None, :] * freqs_hz[None, :, None]
    per_path = np.empty(phase.shape, dtype=np.complex128)  # (V, N, M)
    per_path.real = amp * np.cos(phase)
    per_path.imag = amp * np.sin(phase)
    starts = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]])
    out = np.zeros((n_frames, len(freqs_hz), n_rx), dtype=np.complex128)
    out[frame[starts]] = np.add.reduceat(per_path, starts, axis=0)
    return out
