"""UWB plots: one channel impulse response with the paths CIR processing found in it; the
tracked tag over the floor plan with the walls, true and mapped."""

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from uwb_node.cir import C, CirConfig, analyse_cir
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.uwb import UwbCirSample
from wais_ros.tools.evaluation.uwb import WallLine, tag_positions


def plot_cir(
    path: Path, sample: UwbCirSample, title: str = "", config: CirConfig | None = None
) -> Path:
    """|CIR| around its paths (time in ns), the first path and each reflection marked with
    its excess length; the chip's own first-path index beside ours when it gave one."""
    config = config or CirConfig()
    paths = analyse_cir(sample.cir, sample.sample_period_s, config)
    if paths is None:
        raise ValueError("no path above the noise in this CIR")
    magnitude = np.abs(sample.cir)
    tap_ns = sample.sample_period_s * 1e9
    last = paths.reflection_index.max() if paths.reflection_index.size else paths.first_path_index
    lo = max(int(paths.first_path_index) - 15, 0)
    hi = min(int(last) + 25, magnitude.size)
    taps = np.arange(lo, hi)
    fig = Figure(figsize=(9, 4))
    ax = fig.subplots()
    ax.plot(taps * tap_ns, magnitude[lo:hi], color="k", lw=1.0, marker=".", ms=3, label="|CIR|")
    noise = float(np.median(magnitude)) / np.sqrt(np.log(2.0))
    ax.axhline(config.threshold_sigma * noise, color="0.6", ls=":", label="detection threshold")
    ax.axvline(paths.first_path_index * tap_ns, color="tab:blue", lw=1.5, label="first path (ours)")
    if np.isfinite(sample.first_path_index):
        chip = sample.first_path_index * tap_ns
        ax.axvline(chip, color="tab:blue", ls="--", lw=1.0, label="first path (chip)")
    for index, excess, power in zip(
        paths.reflection_index, paths.reflection_excess_m, paths.reflection_power_db, strict=True
    ):
        ax.axvline(index * tap_ns, color="tab:red", lw=1.2)
        ax.annotate(
            f"+{excess:.2f} m\n{power:.1f} dB",
            (index * tap_ns, magnitude[lo:hi].max() * 0.9),
            color="tab:red",
            fontsize=8,
            ha="left",
        )
    ax.plot([], [], color="tab:red", label="reflection (excess = TDoA x c)")
    ax.set_xlabel(f"time (ns, 1 tap = {tap_ns:.4f} ns = {sample.sample_period_s * C:.3f} m)")
    ax.set_ylabel("amplitude (accumulator units)")
    ax.set_title(title or f"CIR {sample.anchor_id} -> {sample.tag_id}")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def plot_uwb_track(
    path: Path,
    tracked: Sequence[OdometrySample],
    truth: Sequence[OdometrySample],
    tag_pose: Sequence[float],
    true_walls: Sequence[WallLine],
    mapped_walls: Sequence[WallLine],
    anchors: dict[str, np.ndarray],
) -> Path:
    """The tag's track (``/uwb/pose``) over the floor plan: its true path, the anchors, the
    true walls (grey) and the mapped ones (red, over their observed extent)."""
    fig = Figure(figsize=(8, 6.5))
    ax = fig.subplots()
    for i, w in enumerate(true_walls):
        xy = np.array([w.start, w.end])
        ax.plot(
            xy[:, 0],
            xy[:, 1],
            color="0.55",
            lw=5,
            alpha=0.6,
            label="wall (true)" if not i else None,
        )
    for i, w in enumerate(mapped_walls):
        xy = np.array([w.start, w.end])
        ax.plot(
            xy[:, 0],
            xy[:, 1],
            color="tab:red",
            lw=1.8,
            ls="--",
            label="wall (mapped)" if not i else None,
        )
    if truth:
        stamps = np.array([t.stamp_ns for t in truth])
        positions, _ = tag_positions(truth, stamps, tag_pose)
        ax.plot(positions[:, 0], positions[:, 1], color="k", lw=1.0, label="tag (true)")
    if tracked:
        p = np.array([t.position for t in tracked])
        ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=0.9, alpha=0.8, label="tag (/uwb/pose)")
    if anchors:
        a = np.array(list(anchors.values()))
        ax.scatter(a[:, 0], a[:, 1], marker="^", s=60, color="tab:green", zorder=5, label="anchors")
        for name, xyz in anchors.items():
            ax.annotate(
                name, (xyz[0], xyz[1]), textcoords="offset points", xytext=(4, 4), fontsize=8
            )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, map)")
    ax.set_ylabel("y (m, map)")
    ax.set_title("UWB: the tracked tag and the walls mapped from its reflections")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
