"""One counter per room for what it processed and what it dropped, and why (DESIGN.md).

Algorithms count; nodes publish and log the counts at a low rate; the offline tools print them
at the end. A drop is never silent: every rejected input increments a named reason.
"""

from collections import Counter
from collections.abc import Callable


class Counters:
    """Named event counts (``frames``, ``dropped/nan_csi``, ...) with rate-limited reporting."""

    def __init__(self, room: str) -> None:
        self.room = room
        self._counts: Counter[str] = Counter()
        self._reported: Counter[str] = Counter()

    def count(self, name: str, n: int = 1) -> None:
        self._counts[name] += n

    def drop(self, reason: str, n: int = 1) -> None:
        """Count one rejected input under ``dropped/<reason>``."""
        self._counts[f"dropped/{reason}"] += n

    def __getitem__(self, name: str) -> int:
        return self._counts[name]

    def snapshot(self) -> dict[str, int]:
        """All counts, sorted by name."""
        return dict(sorted(self._counts.items()))

    def dropped(self) -> dict[str, int]:
        """Only the drops, by reason."""
        return {
            k.split("/", 1)[1]: v for k, v in self.snapshot().items() if k.startswith("dropped/")
        }

    def summary(self) -> str:
        """One line: ``room: frames=10 dropped/nan_csi=2``."""
        body = " ".join(f"{k}={v}" for k, v in self.snapshot().items()) or "nothing yet"
        return f"{self.room}: {body}"

    def report_new_drops(self, log: Callable[[str], None]) -> None:
        """Log the drops since the last report (call at a low rate, e.g. once a second)."""
        new = {
            k: v - self._reported[k] for k, v in self._counts.items() if k.startswith("dropped/")
        }
        new = {k: v for k, v in new.items() if v > 0}
        if new:
            log(
                f"{self.room} dropped: " + ", ".join(f"{k[8:]}={v}" for k, v in sorted(new.items()))
            )
            self._reported.update(new)
