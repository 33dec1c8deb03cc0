"""The real DecaRanging logs (Kolakowski 2018, CC BY 4.0) and their surveyed geometry."""

import csv
from pathlib import Path

import numpy as np

#: M. Kolakowski, "UWB Channel Impulse Responses Registered in a Furnished Apartment" (2021),
#: doi:10.5281/zenodo.4742391; logs 1, 3, 6, 12 of 57
KOLAKOWSKI = Path(__file__).resolve().parents[3] / "shared" / "data" / "uwb" / "kolakowski-2018"
LOGS = ("1", "3", "6", "12")


def _rows(name: str) -> list[dict[str, str]]:
    with (KOLAKOWSKI / name).open() as f:
        return list(csv.DictReader(f))


def log_path(log: str) -> Path:
    return KOLAKOWSKI / f"{log}.log.gz"


def label(log: str) -> str:
    """LOS, NLOS or NDP NLOS (no direct path)."""
    return {r["file_id"]: r["label"] for r in _rows("labels.csv")}[log]


def distance_2d(log: str) -> float:
    """The surveyed anchor-tag distance of a log (2D: the dataset gives no heights)."""
    anchors = {r["location"]: (float(r["x"]), float(r["y"])) for r in _rows("anchors.csv")}
    tags = {r["location"]: (float(r["x"]), float(r["y"])) for r in _rows("tags.csv")}
    pair = {r["file_number"]: r for r in _rows("pairs.csv")}[log]
    a, t = anchors[pair["anchor_location"]], tags[pair["tag_location"]]
    return float(np.hypot(a[0] - t[0], a[1] - t[1]))
