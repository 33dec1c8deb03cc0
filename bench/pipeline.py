"""``wais run`` on ``office``: how many times faster than real time (target >= 30x)."""

import shutil
import subprocess
import tempfile
from pathlib import Path

from bench.recordings import WAIS, calibrated_params, recording
from wais_ros.tools.pipeline import read_summary

TARGET_SPEEDUP = 30.0


def main() -> int:
    bag, params = recording("office"), calibrated_params("office")
    out = Path(tempfile.mkdtemp(prefix="wais-bench-run-")) / "out"
    try:
        subprocess.run(
            [
                WAIS,
                "run",
                str(bag),
                "--params",
                str(params),
                "--out",
                str(out),
                "--quiet",
            ],
            check=True,
        )
        summary = read_summary(out)
    finally:
        shutil.rmtree(out.parent, ignore_errors=True)
    if summary is None:
        raise RuntimeError(f"wais run wrote no summary into {out}")
    speedup = summary.speedup
    print(f"{'figure':<44}{'measured':>12}{'target':>12}")
    print(f"{'recording duration (s)':<44}{summary.recording_s:>12.0f}{'':>12}")
    print(f"{'wall time of wais run (s)':<44}{summary.wall_s:>12.1f}{'':>12}")
    print(f"{'speed (recording s / wall s)':<44}{speedup:>11.1f}x{'>= 30x':>12}")
    print(f"{'bearing CPU (s)':<44}{summary.bearing_cpu_s:>12.1f}{'':>12}")
    print(f"{'graph CPU (s)':<44}{summary.graph_cpu_s:>12.1f}{'':>12}")
    return 0 if speedup >= TARGET_SPEEDUP else 1


if __name__ == "__main__":
    raise SystemExit(main())
