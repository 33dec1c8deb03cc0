"""Simulated recordings the benchmarks share, generated once per machine, seed and simulator.

A cached recording is named after a digest of its scenario file (with what it extends) and of the
simulator's source, so editing either makes a new one instead of reusing a stale recording.
"""

import os
import subprocess
import sys
from pathlib import Path

from wais_ros.sim.scenario import recording_digest

CACHE = Path(os.environ.get("WAIS_BENCH_CACHE", "/tmp/wais-bench"))
WAIS = str(Path(sys.executable).parent / "wais")


def recording(scenario: str, seed: int = 1) -> Path:
    """The ``wais sim`` recording of ``scenario`` (made now if it is not cached yet)."""
    path = CACHE / f"{scenario}-seed{seed}-{recording_digest(scenario)}"
    if not (path / "metadata.yaml").exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        subprocess.run(["rm", "-rf", str(path)], check=True)
        subprocess.run(
            [WAIS, "sim", "--scenario", scenario, "--seed", str(seed), "--out", str(path)],
            check=True,
        )
    return path
