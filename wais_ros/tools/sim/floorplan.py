"""The floor plan as arrays: wall segments with their losses, crossings and mirror images.

Walls are vertical and span floor to ceiling, so whether a ray crosses a wall and where it
reflects is decided in the plan (x, y); heights only change path lengths.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Crossings closer than this to a segment's end do not count (a ray leaving a wall it reflected
#: off, or grazing the edge of a door frame).
_EDGE = 1e-9


@dataclass(frozen=True)
class FloorPlan:
    """Wall segments ``start[w] -> end[w]`` with per-wall penetration/reflection loss (dB)."""

    start: np.ndarray  # (W, 2)
    end: np.ndarray  # (W, 2)
    penetration_db: np.ndarray  # (W,)
    reflection_db: np.ndarray  # (W,)

    @classmethod
    def from_walls(cls, walls: Sequence[Any], materials: Mapping[str, Any]) -> "FloorPlan":
        """From a scenario's walls (``start``, ``end``, ``material``) and its materials."""
        return cls(
            start=np.array([w.start for w in walls], dtype=np.float64).reshape(-1, 2),
            end=np.array([w.end for w in walls], dtype=np.float64).reshape(-1, 2),
            penetration_db=np.array([materials[w.material].penetration_db for w in walls]),
            reflection_db=np.array([materials[w.material].reflection_db for w in walls]),
        )

    @property
    def n_walls(self) -> int:
        return len(self.start)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cross: np.ndarray = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return cross


def segment_params(
    p: np.ndarray, q: np.ndarray, start: np.ndarray, end: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Where segments ``p -> q`` meet the lines of walls ``start -> end``.

    Returns ``(u, t)`` broadcast over the leading axes of ``p``/``q`` and the wall axis (last):
    the meeting point is ``p + u (q - p) = start + t (end - start)``; NaN where parallel.
    """
    d = (q - p)[..., None, :]
    e = end - start
    denom = _cross(d, e)
    w = start - p[..., None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = _cross(w, e) / denom
        t = _cross(w, d) / denom
    return u, t


def crossings(p: np.ndarray, q: np.ndarray, plan: FloorPlan) -> np.ndarray:
    """Boolean ``(..., W)``: does the open segment ``p -> q`` pass through wall w."""
    u, t = segment_params(p, q, plan.start, plan.end)
    return (u > _EDGE) & (u < 1 - _EDGE) & (t >= 0.0) & (t <= 1.0)


def penetration_loss_db(p: np.ndarray, q: np.ndarray, plan: FloorPlan) -> np.ndarray:
    """Sum of the losses of the walls the segment ``p -> q`` passes through, dB."""
    if plan.n_walls == 0:
        return np.zeros(np.broadcast_shapes(p.shape, q.shape)[:-1])
    loss_db: np.ndarray = crossings(p, q, plan) @ plan.penetration_db
    return loss_db


def mirror_points(point: np.ndarray, plan: FloorPlan) -> np.ndarray:
    """``(W, 2)``: the image of a plan point in the line of each wall (image-source method)."""
    e = plan.end - plan.start
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
    dist = np.sum((point - plan.start) * n, axis=1, keepdims=True)
    mirrored: np.ndarray = point - 2.0 * dist * n
    return mirrored
