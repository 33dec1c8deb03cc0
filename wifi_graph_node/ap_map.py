"""AP map persistence (YAML a user can read) and the uncertainty ellipsoid of an AP.

A robot re-entering a known building loads the map at start, so its first bearings already
correct it (once they have checked the map: :func:`against_map`); the map is written on shutdown
or on request.
"""

import os
import tempfile
from pathlib import Path

import numpy as np
import yaml

from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import quaternion_from_matrix
from wais_ros.core.measurements import AccessPointEstimate, mac_from_str, mac_to_str
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.initialisation import Rays, Triangulation, explains, fuse_with_map, triangulate

FORMAT = "wais-ros ap map 1"


def save_ap_map(path: Path, aps: list[AccessPointEstimate], frame_id: str) -> None:
    """Write the APs (position, 3x3 covariance, bearings fused) to a YAML file, atomically."""
    document = {
        "format": FORMAT,
        "frame_id": frame_id,
        "access_points": [
            {
                "txmac": mac_to_str(ap.txmac),
                "position": [float(v) for v in ap.position],
                "covariance": [float(v) for v in np.asarray(ap.covariance).reshape(9)],
                "n_bearings": int(ap.n_bearings),
            }
            for ap in aps
        ],
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(yaml.safe_dump(document, sort_keys=False))
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def fallback_paths(path: Path) -> list[Path]:
    """Where a map goes when ``path`` cannot be written: ``$ROS_HOME/wais`` (``~/.ros``), then
    the temporary directory."""
    ros_home = Path(os.environ.get("ROS_HOME") or Path.home() / ".ros")
    name = path.name or "ap_map.yaml"
    return [ros_home / "wais" / name, Path(tempfile.gettempdir()) / f"wais-{os.getuid()}" / name]


def save_ap_map_somewhere(path: Path, aps: list[AccessPointEstimate], frame_id: str) -> Path:
    """Save to ``path`` or, failing that, the first of :func:`fallback_paths` that works (a
    map learnt over a shift must not be lost to a typo); the path written, or WaisError."""
    failures = []
    for candidate in [Path(path), *fallback_paths(Path(path))]:
        try:
            save_ap_map(candidate, aps, frame_id)
            return candidate
        except OSError as exc:
            failures.append(f"{candidate}: {exc.strerror or exc}")
    raise WaisError("the AP map could not be written anywhere: " + "; ".join(failures))


def load_ap_map(path: Path) -> list[AccessPointEstimate]:
    """The APs of a map file; WaisError naming the problem when it cannot be used."""
    try:
        document = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise WaisError(f"AP map {path}: cannot read it ({exc})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise WaisError(f"AP map {path}: not a '{FORMAT}' file")
    aps = []
    for i, entry in enumerate(document.get("access_points") or []):
        try:
            txmac = mac_from_str(str(entry["txmac"]))
            position = np.asarray(entry["position"], dtype=np.float64)
            covariance = np.asarray(entry["covariance"], dtype=np.float64).reshape(3, 3)
            n_bearings = int(entry.get("n_bearings", 0))
        except (KeyError, TypeError, ValueError) as exc:
            raise WaisError(f"AP map {path}: access_points[{i}] is malformed ({exc})") from None
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise WaisError(f"AP map {path}: access_points[{i}].position must be 3 numbers")
        if not np.all(np.isfinite(covariance)) or np.any(np.linalg.eigvalsh(covariance) <= 0):
            raise WaisError(
                f"AP map {path}: access_points[{i}].covariance is not positive definite"
            )
        aps.append(AccessPointEstimate(txmac, position, covariance, n_bearings))
    return aps


def map_prior(
    position: np.ndarray, covariance: np.ndarray, scale: float, height_sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    """The prior a loaded AP gets: its saved covariance times ``scale``, except a height the
    map did not observe (its variance above the height prior's), which gets the height prior
    (azimuths cannot observe it: a loose prior would let it wander)."""
    cov = np.asarray(covariance, dtype=np.float64) * scale
    if cov[2, 2] > height_sigma**2:
        cov[2, :2] = cov[:2, 2] = 0.0
        cov[2, 2] = height_sigma**2
    return position, cov


def against_map(
    rays: Rays, position: np.ndarray, covariance: np.ndarray, cfg: GraphConfig, max_std: float
) -> tuple[np.ndarray | None, Triangulation | None]:
    """A loaded AP's position (3x3 ``covariance``) against its rays: where to start it (the
    map's position where the rays point at it, the fused one where their triangulation agrees
    within both covariances; None: they do not tell yet, or they disagree) and the
    triangulation (None if not needed or not found)."""
    horizontal = position[:2]
    if explains(rays, horizontal, cfg.ap_min_bearings, cfg.ap_inlier_angle, max_std):
        return position, None
    found = triangulate(rays, cfg.ap_min_bearings, cfg.ap_min_spread, cfg.ap_inlier_angle, max_std)
    if found is None:
        return None, None
    fused = fuse_with_map(found, horizontal, covariance[:2, :2])
    return (None if fused is None else np.append(fused, position[2])), found


def uncertainty_ellipsoid(
    covariance: np.ndarray, n_sigma: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Diameters along the principal axes and the ``(x, y, z, w)`` orientation of the ellipsoid.

    For an RViz/Foxglove SPHERE marker: ``scale`` = diameters, ``pose.orientation`` = rotation.
    """
    cov = 0.5 * (np.asarray(covariance, dtype=np.float64) + np.asarray(covariance).T)
    values, vectors = np.linalg.eigh(cov)
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    diameters = 2.0 * n_sigma * np.sqrt(np.maximum(values, 0.0))
    return diameters, quaternion_from_matrix(vectors)
