"""Simulated recordings the benchmarks share, generated once per machine and seed."""

import os
import subprocess
import sys
from pathlib import Path

CACHE = Path(os.environ.get("WAIS_BENCH_CACHE", "/tmp/wais-bench"))
WAIS = str(Path(sys.executable).parent / "wais")


def recording(scenario: str, seed: int = 1) -> Path:
    """The ``wais sim`` recording of ``scenario`` (made now if it is not cached yet)."""
    path = CACHE / f"{scenario}-seed{seed}"
    if not (path / "metadata.yaml").exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        subprocess.run(["rm", "-rf", str(path)], check=True)
        subprocess.run(
            [WAIS, "sim", "--scenario", scenario, "--seed", str(seed), "--out", str(path)],
            check=True,
        )
    return path
