"""CPU share and resident memory of running processes, sampled from /proc (Linux).

Used by ``wais launch --resources FILE`` to record what each node costs during a live run, and
by ``wais eval --resources FILE`` and the benchmarks to report it.
"""

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from wais_ros.tools.outputs import write_text_output

_TICKS = os.sysconf("SC_CLK_TCK")
_PAGE = os.sysconf("SC_PAGE_SIZE")


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds a process has used (None once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / _TICKS


def rss_mb(pid: int) -> float | None:
    """Resident set size in MB (None once the process is gone)."""
    try:
        pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return None
    return pages * _PAGE / 1e6


@dataclass
class ResourceTrace:
    """Samples of each named process: ``t_s`` since start, CPU share (cores), RSS (MB)."""

    t_s: list[float] = field(default_factory=list)
    cpu: dict[str, list[float]] = field(default_factory=dict)
    rss_mb: dict[str, list[float]] = field(default_factory=dict)

    def save(self, path: str | Path) -> None:
        write_text_output(path, json.dumps(asdict(self)) + "\n", "resource trace")

    @classmethod
    def load(cls, path: str | Path) -> "ResourceTrace":
        return cls(**json.loads(Path(path).read_text()))

    def figures(self, settle_s: float = 60.0) -> dict[str, float]:
        """Mean CPU (cores), peak RSS, and RSS growth after ``settle_s`` (MB/s), per process."""
        out: dict[str, float] = {}
        total_cpu = 0.0
        total_rss = [0.0] * len(self.t_s)
        for name, cpu in self.cpu.items():
            mean = sum(cpu) / len(cpu) if cpu else 0.0
            rss = self.rss_mb[name]
            out[f"{name}_cpu_mean_cores"] = mean
            out[f"{name}_rss_peak_mb"] = max(rss) if rss else 0.0
            total_cpu += mean
            total_rss = [a + b for a, b in zip(total_rss, rss, strict=False)]
        out["total_cpu_mean_cores"] = total_cpu
        out["total_rss_peak_mb"] = max(total_rss) if total_rss else 0.0
        late = [(t, r) for t, r in zip(self.t_s, total_rss, strict=False) if t >= settle_s]
        if len(late) >= 2 and late[-1][0] > late[0][0]:
            out["total_rss_growth_mb_per_s"] = (late[-1][1] - late[0][1]) / (
                late[-1][0] - late[0][0]
            )
        return out


class ResourceSampler:
    """Call :meth:`sample` periodically; CPU share is measured between consecutive samples."""

    def __init__(self, pids: dict[str, int]) -> None:
        self.pids = pids
        self.trace = ResourceTrace(cpu={n: [] for n in pids}, rss_mb={n: [] for n in pids})
        self._t0 = time.monotonic()
        self._last = {n: (self._t0, cpu_seconds(p) or 0.0) for n, p in pids.items()}

    def sample(self) -> None:
        now = time.monotonic()
        readings = {n: (cpu_seconds(p), rss_mb(p)) for n, p in self.pids.items()}
        whole = {n: (c, r) for n, (c, r) in readings.items() if c is not None and r is not None}
        if len(whole) < len(readings):
            return  # a process is gone: stop adding half samples
        self.trace.t_s.append(now - self._t0)
        for name, (cpu, rss) in whole.items():
            t_prev, cpu_prev = self._last[name]
            self.trace.cpu[name].append((cpu - cpu_prev) / max(now - t_prev, 1e-6))
            self.trace.rss_mb[name].append(rss)
            self._last[name] = (now, cpu)
