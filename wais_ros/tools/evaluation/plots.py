"""The plots a user looks at: trajectories over the floor plan, error over time, bearing CDFs."""

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from wais_ros.core.measurements import OdometrySample
from wais_ros.tools.evaluation.report import ReferenceData, RunData
from wais_ros.tools.evaluation.trajectory import position_errors

#: A floor plan for the plots: wall segments ``((x0, y0), (x1, y1))``.
Walls = list[tuple[tuple[float, float], tuple[float, float]]]


def scenario_walls(scenario: str) -> Walls:
    """The wall segments of a simulator scenario (a shipped name or a YAML file)."""
    from wais_ros.tools.sim.scenario import load_scenario

    return [(w.start, w.end) for w in load_scenario(scenario).walls]


def _xy(samples: Sequence[OdometrySample]) -> np.ndarray:
    return np.array([s.position[:2] for s in samples]) if samples else np.zeros((0, 2))


def plot_trajectories(
    path: Path, run: RunData, reference: ReferenceData, walls: Walls | None = None
) -> Path:
    """Ground truth, odometry alone and ours over the floor plan, with the APs (2-sigma)."""
    fig = Figure(figsize=(10, 7))
    ax = fig.subplots()
    for (x0, y0), (x1, y1) in walls or []:
        ax.plot([x0, x1], [y0, y1], color="0.6", lw=1.5, zorder=1)
    tracks: list[tuple[str, list[OdometrySample], dict[str, Any]]] = [
        ("ground truth", reference.ground_truth, dict(color="k", lw=1.2)),
        ("odometry alone", reference.odometry, dict(color="tab:red", lw=0.9, alpha=0.8)),
        ("wais-ros (real time)", run.odometry, dict(color="tab:blue", lw=0.9)),
    ]
    for label, samples, style in tracks:
        xy = _xy(samples)
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], label=label, **style)
    for ap in reference.access_points:
        ax.plot(*ap.position[:2], marker="*", ms=14, color="gold", mec="k", zorder=5)
    for i, ap in enumerate(run.access_points):
        cov = np.asarray(ap.covariance)[:2, :2]
        values, vectors = np.linalg.eigh(cov)
        angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
        width, height = 4.0 * np.sqrt(np.maximum(values[::-1], 1e-6))
        ax.add_patch(
            Ellipse(
                (float(ap.position[0]), float(ap.position[1])),
                width,
                height,
                angle=angle,
                fc="none",
                ec="tab:green",
                lw=1.5,
            )
        )
        ax.plot(
            *ap.position[:2],
            "o",
            color="tab:green",
            ms=5,
            label="AP estimate (2σ)" if i == 0 else None,
        )
    ax.plot([], [], "*", color="gold", mec="k", ms=12, label="AP truth")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, map)")
    ax.set_ylabel("y (m, map)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Trajectories over the floor plan")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_error_over_time(path: Path, run: RunData, reference: ReferenceData) -> Path:
    """Position error of the odometry alone and of ours against time."""
    fig = Figure(figsize=(10, 4))
    ax = fig.subplots()
    for label, samples, color in (
        ("odometry alone", reference.odometry, "tab:red"),
        ("wais-ros (real time)", run.odometry, "tab:blue"),
    ):
        if samples:
            t, err = position_errors(samples, reference.ground_truth)
            ax.plot(t, err, label=label, color=color, lw=0.9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.legend()
    ax.grid(alpha=0.3)
    ax.set_title("Translation error over time")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_bearing_cdf(path: Path, errors_deg: dict[str, np.ndarray]) -> Path:
    """The CDF of absolute bearing error, one curve per algorithm (or configuration)."""
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for label, errors in errors_deg.items():
        errors = np.abs(np.asarray(errors, dtype=np.float64))
        errors = np.sort(errors[np.isfinite(errors)])  # NaN: no true bearing to compare with
        if errors.size:
            ax.plot(errors, np.arange(1, errors.size + 1) / errors.size, label=label)
    ax.set_xlabel("absolute bearing error (deg)")
    ax.set_ylabel("fraction of bearings")
    ax.set_xlim(0, 60)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Bearing error CDF")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path
