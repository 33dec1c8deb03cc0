"""Coarse-to-fine search of the bearing that maximises a score (the WAIS paper, Eq. 4).

The search covers ``[low, high]`` (radians): the full circle for a square array, the paper's
-160..160 deg for a robot whose body shadows the rear, and a half plane for a ULA, which cannot
tell a bearing from its mirror about the array axis (docs/FACTS.md section 3).
"""

from collections.abc import Callable

import numpy as np

from wais_ros.core.array_geometry import is_linear
from wais_ros.core.errors import ConfigError
from wais_ros.core.geometry import wrap_angle

#: scores of bearings: an array of grid indices in, an array of scores out
Score = Callable[[np.ndarray], np.ndarray]


class BearingSearch:
    """A coarse grid over the searched range ``[low, high]`` (radians), then a fine grid
    around the best coarse bearing (``fine[i]`` belongs to ``coarse[i]``, kept in range)."""

    def __init__(self, low: float, high: float, coarse_step: float, fine_step: float) -> None:
        self.low, self.high = float(low), float(high)
        self.full_circle = self.high - self.low >= 2.0 * np.pi - 1e-9
        if self.full_circle:
            n = max(round(2.0 * np.pi / coarse_step), 8)
            self.coarse = -np.pi + 2.0 * np.pi * np.arange(1, n + 1) / n
        else:
            n = max(int(np.ceil((self.high - self.low) / coarse_step)) + 1, 2)
            self.coarse = np.linspace(self.low, self.high, n)
        offsets = np.arange(-coarse_step, coarse_step + fine_step / 2, fine_step)
        fine = self.coarse[:, None] + offsets
        self.fine = fine if self.full_circle else np.clip(fine, self.low, self.high)

    def best(self, coarse_scores: np.ndarray, fine_scores: Score) -> np.ndarray:
        """The bearings in (-pi, pi] with the best scores, one per row of ``coarse_scores``.

        ``coarse_scores`` ``(E, n_coarse)`` score :attr:`coarse`; ``fine_scores`` maps the
        index of each row's best coarse bearing ``(E,)`` to scores ``(E, n_fine)`` of the
        bearings ``fine[index]``.
        """
        index = np.argmax(coarse_scores, axis=1)
        best = np.argmax(fine_scores(index), axis=1)
        fine: np.ndarray = self.fine[index, best]
        return wrap_angle(fine)


def search_for_array(
    positions: np.ndarray,
    min_deg: float,
    max_deg: float,
    coarse_step_deg: float,
    fine_step_deg: float,
) -> BearingSearch:
    """The search a configuration asks for, narrowed to a half plane for a ULA.

    ConfigError for an empty or inverted range, bad steps, or a ULA asked for more than the
    half plane it can resolve.
    """
    if not (-180.0 <= min_deg < max_deg <= 180.0):
        raise ConfigError(
            "search_min_deg/search_max_deg must satisfy -180 <= min < max <= 180, "
            f"got {min_deg}..{max_deg}"
        )
    if not (0.0 < fine_step_deg <= coarse_step_deg <= 30.0):
        raise ConfigError(
            "need 0 < fine_step_deg <= coarse_step_deg <= 30, "
            f"got {fine_step_deg} and {coarse_step_deg}"
        )
    low, high = np.radians(min_deg), np.radians(max_deg)
    if is_linear(positions):
        low, high = _half_plane(positions, low, high, min_deg, max_deg)
    return BearingSearch(low, high, np.radians(coarse_step_deg), np.radians(fine_step_deg))


def _half_plane(
    positions: np.ndarray, low: float, high: float, min_deg: float, max_deg: float
) -> tuple[float, float]:
    """The ULA's half plane centred on the array normal (the +x side, else +y)."""
    centred = positions - positions.mean(axis=0)
    axis = np.linalg.svd(centred)[2][0]
    normal = np.array([-axis[1], axis[0]])
    if normal[0] < -1e-12 or (abs(normal[0]) <= 1e-12 and normal[1] < 0):
        normal = -normal
    centre = float(np.arctan2(normal[1], normal[0]))
    if max_deg - min_deg >= 360.0 - 1e-9:
        return centre - np.pi / 2, centre + np.pi / 2
    if high - low > np.pi + 1e-9:
        raise ConfigError(
            f"a linear array (ULA) resolves only a half plane; search_min_deg..search_max_deg "
            f"= {min_deg}..{max_deg} spans more than 180 deg "
            f"(its half plane is {np.degrees(centre) - 90:.0f}..{np.degrees(centre) + 90:.0f})"
        )
    return low, high
