"""What the dataset ingests (plaza, librsf, hanyang) share: their files read as text or one
clear error, and rows no recording should hold left out and counted, in the ingest's notes.

A row is left out when its stamp is not finite or outside ROS time (``builtin_interfaces/Time``
holds int32 seconds), or when it is a range uwb_node would drop (:class:`uwb_node.ingest.
UwbIngest`'s checks, the one place they are made: NaN or negative range or sigma, an anchor
10^300 m away), or for a reason of the dataset's own (a short line, a zero wheel base).
"""

import math
from pathlib import Path

from uwb_node.config import UwbConfig
from uwb_node.ingest import UwbIngest
from wais_ros.core.counters import Counters
from wais_ros.core.errors import WaisError
from wais_ros.core.time import NS_PER_S
from wais_ros.core.uwb import UwbRangeMeasurement

#: the latest stamp a ROS message can hold (int32 seconds)
MAX_STAMP_NS = (2**31 - 1) * NS_PER_S


def in_ros_time(stamp_ns: float) -> bool:
    """Whether a stamp is one a ROS message can hold (not NaN, not before 1970 nor past 2038)."""
    return math.isfinite(stamp_ns) and 0.0 <= stamp_ns <= MAX_STAMP_NS


def read_text(path: Path) -> str:
    """The text of a dataset file; WaisError naming it when it cannot be read as text."""
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise WaisError(f"cannot read {path}: {exc}") from None


class RowChecks:
    """One dataset ingest's checks of its rows, each row left out counted by reason."""

    def __init__(self) -> None:
        self.counters = Counters("ingest")
        self._uwb = UwbIngest(UwbConfig(), self.counters)

    def stamp(self, ns: float, what: str) -> int | None:
        """``ns`` as a stamp (rounded), or None (counted ``<what>/bad_stamp``)."""
        if in_ros_time(ns):
            return round(ns)
        self.counters.drop(f"{what}/bad_stamp")
        return None

    def drop(self, reason: str, n: int = 1) -> None:
        """Count rows left out for a reason of the dataset's own."""
        self.counters.drop(reason, n)

    def range(self, measured: UwbRangeMeasurement) -> UwbRangeMeasurement | None:
        """The range as uwb_node would take it, or None (counted under the node's reason)."""
        return self._uwb.range(measured)

    def notes(self) -> list[str]:
        """One note of the rows left out, if any."""
        dropped = self.counters.dropped()
        if not dropped:
            return []
        return ["rows left out: " + ", ".join(f"{k}={v}" for k, v in dropped.items())]
