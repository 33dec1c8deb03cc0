"""Log-normal shadowing that is the same when the robot comes back to the same place.

A stationary Gaussian field over the floor (random Fourier features of a Gaussian correlation
with the scenario's decorrelation distance), one per access point, in dB.
"""

import numpy as np

_FEATURES = 64


class ShadowingField:
    """``field(xy) -> dB``: zero mean, deviation ``sigma_db``, smooth over ``distance_m``."""

    def __init__(self, sigma_db: float, distance_m: float, rng: np.random.Generator) -> None:
        self.sigma_db = sigma_db
        self.omega = rng.normal(0.0, 1.0 / distance_m, (_FEATURES, 2))
        self.phase = rng.uniform(0.0, 2.0 * np.pi, _FEATURES)

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        if self.sigma_db == 0:
            return np.zeros(len(xy))
        waves = np.cos(np.asarray(xy) @ self.omega.T + self.phase)
        loss_db: np.ndarray = self.sigma_db * np.sqrt(2.0 / _FEATURES) * waves.sum(axis=-1)
        return loss_db
