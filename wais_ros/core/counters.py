"""One counter per room for what it processed and what it dropped, and why (docs/ARCHITECTURE.md).

Algorithms count; nodes publish the counts on ``/diagnostics`` once a second, warn the first
time each drop cause appears and log one summary line every ``summary_period``
(``wais_ros.core.ros.diagnostics``); the offline tools print them at the end. A drop is never
silent: every rejected input increments a named reason.
"""

from collections import Counter
from dataclasses import dataclass
from enum import IntEnum

from wais_ros.core.config import param

DROPPED = "dropped/"


class Level(IntEnum):
    """The levels of ``diagnostic_msgs/DiagnosticStatus``."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass
class ReportingConfig:
    """How a node reports its counters: the parameters every node's config inherits."""

    summary_period: float = param(
        30.0, "seconds between two summary lines of the node's counters in the log; 0 = never"
    )


class Counters:
    """Named event counts (``frames``, ``dropped/nan_csi``, ...)."""

    def __init__(self, room: str) -> None:
        self.room = room
        self._counts: Counter[str] = Counter()

    def count(self, name: str, n: int = 1) -> None:
        self._counts[name] += n

    def drop(self, reason: str, n: int = 1) -> None:
        """Count one rejected input under ``dropped/<reason>``."""
        self._counts[DROPPED + reason] += n

    def __getitem__(self, name: str) -> int:
        return self._counts[name]

    def snapshot(self) -> dict[str, int]:
        """All counts, sorted by name."""
        return dict(sorted(self._counts.items()))

    def dropped(self) -> dict[str, int]:
        """Only the drops, by reason."""
        return {
            k.removeprefix(DROPPED): v for k, v in self.snapshot().items() if k.startswith(DROPPED)
        }

    def summary(self) -> str:
        """One line: ``room: frames=10 dropped/nan_csi=2``."""
        return summary_line(self.room, self.snapshot())


def summary_line(room: str, counts: dict[str, int]) -> str:
    """``room: frames=10 dropped/nan_csi=2`` (``counts`` sorted by name)."""
    body = " ".join(f"{k}={v}" for k, v in counts.items()) or "nothing yet"
    return f"{room}: {body}"
