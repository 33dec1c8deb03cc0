"""The live budget: the nodes fed at real time by ``wais replay`` with ``office``.

Targets: <= 0.2 of a core together on average, <= 300 MB RSS in total (<= 150 MB composed),
memory flat after the first minute. The baseline, measured in the same run, is a bare rclpy
process (the floor any ROS 2 Python node pays).

The CPU target is checked on the fed run: from the moment ``wais replay`` starts publishing (it
waits for the nodes' subscriptions) to the end. The mean including the nodes' start-up (imports,
DDS discovery: a few CPU seconds, which weigh ~0.03 cores in a 120 s run) is printed beside it.
"""

import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.recordings import WAIS, calibrated_params, recording
from wais_ros.tools.resources import ResourceTrace, rss_mb

DURATION_S = float(os.environ.get("WAIS_LIVE_BENCH_S", "300"))
BARE_RCLPY = "import rclpy, time; rclpy.init(); n = rclpy.create_node('bare'); time.sleep(30)"


def _bare_rclpy_rss() -> float:
    proc = subprocess.Popen([sys.executable, "-c", BARE_RCLPY])
    time.sleep(5.0)
    rss = rss_mb(proc.pid) or 0.0
    proc.kill()
    proc.wait()
    return rss


def _fed_cpu(trace: ResourceTrace, start_s: float) -> dict[str, float]:
    """Mean CPU (cores) per process and in total over the samples taken after ``start_s``."""
    late = [i for i, t in enumerate(trace.t_s) if t >= start_s + 1.0]  # 1 s sample windows
    out = {
        f"{n}_cpu_fed_cores": sum(c[i] for i in late) / max(len(late), 1)
        for n, c in trace.cpu.items()
    }
    out["total_cpu_fed_cores"] = sum(out.values())
    return out


def _live_run(bag: Path, params: Path, composed: bool, workdir: Path) -> dict[str, float]:
    resources = workdir / f"resources-{'composed' if composed else 'processes'}.json"
    started = time.monotonic()
    launch = subprocess.Popen(
        [
            WAIS,
            "launch",
            "--params",
            str(params),
            "--resources",
            str(resources),
            *(["--composed"] if composed else []),
            "--",
            "-p",
            "use_sim_time:=true",
            "-p",
            f"port:={random.randint(20000, 40000)}",
        ],
        stdout=subprocess.DEVNULL,
    )
    fed_from_s = float("inf")
    try:
        replay = subprocess.Popen(
            [
                WAIS,
                "replay",
                str(bag),
                "--topics",
                "/csi",
                "/odom",
                "--wait-for",
                "/csi",
                "/odom",
                "--duration",
                str(DURATION_S),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert replay.stdout is not None  # stdout=PIPE
        for line in replay.stdout:
            if line.startswith("replaying"):  # the nodes are subscribed: publishing starts
                fed_from_s = time.monotonic() - started
        if replay.wait() != 0:
            raise subprocess.CalledProcessError(replay.returncode, replay.args)
    finally:
        launch.send_signal(signal.SIGINT)
        launch.wait(timeout=60)
    trace = ResourceTrace.load(resources)
    return {**trace.figures(settle_s=60.0), **_fed_cpu(trace, fed_from_s)}


def main() -> int:
    env_ok = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
    if not env_ok:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ["ROS_DOMAIN_ID"] = str(random.randint(1, 100))
    bag, params = recording("office"), calibrated_params("office")  # bearings as a user's
    bare = _bare_rclpy_rss()
    workdir = Path(tempfile.mkdtemp(prefix="wais-bench-live-"))
    split = _live_run(bag, params, composed=False, workdir=workdir)
    composed = _live_run(bag, params, composed=True, workdir=workdir)
    rows = [
        ("CPU, three processes (cores, mean, fed)", split["total_cpu_fed_cores"], "<= 0.2"),
        ("  with start-up (cores, mean)", split["total_cpu_mean_cores"], ""),
        ("RSS, three processes (MB, peak)", split["total_rss_peak_mb"], "<= 300"),
        ("  ratio to a bare rclpy process", split["total_rss_peak_mb"] / bare, ""),
        (
            "RSS growth after 60 s (MB/s)",
            split.get("total_rss_growth_mb_per_s", float("nan")),
            "~0",
        ),
        ("CPU, composed (cores, mean, fed)", composed["total_cpu_fed_cores"], "<= 0.2"),
        ("  with start-up (cores, mean)", composed["total_cpu_mean_cores"], ""),
        ("RSS, composed (MB, peak)", composed["total_rss_peak_mb"], "<= 150"),
        ("  ratio to a bare rclpy process", composed["total_rss_peak_mb"] / bare, ""),
        (
            "RSS growth composed after 60 s (MB/s)",
            composed.get("total_rss_growth_mb_per_s", float("nan")),
            "~0",
        ),
    ]
    print(f"live run: {DURATION_S:.0f} s of office at real time; bare rclpy RSS {bare:.0f} MB")
    for name in ("csi_node", "processing_node", "wifi_graph_node"):
        print(
            f"  {name}: {split[f'{name}_cpu_fed_cores']:.3f} cores fed "
            f"({split[f'{name}_cpu_mean_cores']:.3f} with start-up), "
            f"{split[f'{name}_rss_peak_mb']:.0f} MB peak"
        )
    print(f"{'figure':<44}{'measured':>12}{'target':>12}")
    for label, value, target in rows:
        print(f"{label:<44}{value:>12.3f}{target:>12}")
    ok = (
        split["total_cpu_fed_cores"] <= 0.2
        and split["total_rss_peak_mb"] <= 300
        and composed["total_rss_peak_mb"] <= 150
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
