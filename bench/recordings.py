"""Simulated recordings (and calibrated params) the benchmarks share, made once per machine.

A cached recording is named after a digest of its scenario file (with what it extends) and of the
simulator's source, so editing either makes a new one instead of reusing a stale recording.
"""

import os
import subprocess
import sys
from pathlib import Path

from wais_ros.core.config import write_params_with
from wais_ros.tools.sim.scenario_files import recording_digest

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


def calibrated_params(scenario: str = "office", seed: int = 1) -> Path:
    """The params of :func:`recording` with the radio calibrated as a user would (and the demo
    does): ``wais calibrate`` on the ``calibration`` scenario, same radio."""
    bag, calibration = recording(scenario, seed), recording("calibration", seed)
    compensation = calibration.with_name(calibration.name + "-compensation")
    if not any(compensation.glob("*.npy")):
        cal_params = calibration / "params.yaml"
        subprocess.run(
            [
                WAIS,
                "calibrate",
                str(calibration),
                "--params",
                str(cal_params),
                "--out",
                str(compensation),
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
    return write_params_with(
        bag / "params.yaml",
        bag.with_name(bag.name + "-calibrated.yaml"),
        "processing_node",
        compensation_dir=str(Path(compensation).resolve()),  # relative: from the file's folder
    )
