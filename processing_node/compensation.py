"""Phase compensation files in the WiROS format (docs/FACTS.md section 3).

A file ``{rx_id}-{chan}.npy`` holds unit-magnitude complex phasors of shape
``(n_used_sub, n_rx, 1)``, multiplied into the CSI of that radio and channel (the WAIS paper,
Section 5.2: ``X_cal = C (.) X``). Every file of the folder is checked at start-up, so a file of
the wrong shape is a clear error then, not a surprise in the middle of a run.
"""

from pathlib import Path

import numpy as np

from processing_node.band import n_used_to_bandwidth
from wais_ros.core.errors import ConfigError

#: how far from unit magnitude a phasor may be before the file is refused
_UNIT_TOLERANCE = 1e-3


def compensation_path(folder: str | Path, rx_id: str, chan: int) -> Path:
    """Where the compensation of one radio and channel lives."""
    return Path(folder) / f"{rx_id}-{chan}.npy"


def _parse_name(path: Path) -> tuple[str, int]:
    rx_id, sep, chan = path.stem.rpartition("-")
    if not sep or not rx_id or not chan.isdigit():
        raise ConfigError(f"compensation file {path} is not named {{rx_id}}-{{chan}}.npy")
    return rx_id, int(chan)


def load_compensation(path: Path, n_rx: int) -> np.ndarray:
    """One compensation file as ``(n_used_sub, n_rx, 1)`` unit phasors; ConfigError if unusable."""
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"compensation file {path} cannot be read: {exc}") from None
    if data.ndim != 3 or data.shape[1] != n_rx or data.shape[2] != 1:
        raise ConfigError(
            f"compensation file {path} has shape {data.shape}, expected (n_used_sub, {n_rx}, 1) "
            f"for the {n_rx} antennas of rx_position"
        )
    if n_used_to_bandwidth(data.shape[0]) is None:
        raise ConfigError(
            f"compensation file {path} has {data.shape[0]} subcarriers; a bandwidth of "
            "20/40/80 MHz uses 50/108/234"
        )
    data = np.asarray(data, dtype=np.complex128)
    magnitude = np.abs(data)
    if not np.all(np.isfinite(data)) or np.any(np.abs(magnitude - 1.0) > _UNIT_TOLERANCE):
        raise ConfigError(f"compensation file {path} must hold finite unit-magnitude phasors")
    phasors: np.ndarray = data / magnitude
    return phasors


def load_compensation_dir(folder: str, n_rx: int) -> dict[tuple[str, int], np.ndarray]:
    """``{(rx_id, chan): phasors}`` of every ``*.npy`` in ``folder`` (empty folder name: none)."""
    if not folder:
        return {}
    path = Path(folder)
    if not path.is_dir():
        raise ConfigError(f"compensation_dir {folder!r} is not a folder")
    return {_parse_name(f): load_compensation(f, n_rx) for f in sorted(path.glob("*.npy"))}


def save_compensation(folder: str | Path, rx_id: str, chan: int, phasors: np.ndarray) -> Path:
    """Write one compensation file (WiROS format); returns its path."""
    phasors = np.asarray(phasors, dtype=np.complex128)
    if phasors.ndim == 2:
        phasors = phasors[:, :, None]
    path = compensation_path(folder, rx_id, chan)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, phasors / np.abs(phasors))
    return path
