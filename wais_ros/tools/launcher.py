"""``wais launch``: the three nodes as processes (or one composed process) with one params file.

A small process supervisor in the spirit of ``ros2 launch``: SIGINT/SIGTERM are forwarded to
every node; when one node dies the others are stopped and the exit status says which died.
"""

import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from wais_ros.core.config import read_params_file
from wais_ros.core.errors import WaisError
from wais_ros.tools.resources import ResourceSampler

NODES = ("csi_node", "processing_node", "wifi_graph_node")
STOP_TIMEOUT_S = 15.0


def node_commands(
    params: Path, nodes: list[str], composed: bool, ros_args: list[str]
) -> dict[str, list[str]]:
    """``{name: argv}`` of the processes to start."""
    bin_dir = Path(sys.executable).parent
    tail = ["--ros-args", "--params-file", str(params), *ros_args]
    if composed:
        argv = [sys.executable, "-m", "wais_ros.tools.ros.entry", "composed", *nodes, *tail]
        return {"composed": argv}
    return {name: [str(bin_dir / name), *tail] for name in nodes}


def _stop(procs: dict[str, subprocess.Popen], log: Callable[[str], None]) -> None:
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for name, proc in procs.items():
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            log(f"{name} did not stop within {STOP_TIMEOUT_S:.0f} s; killing it")
            proc.kill()
            proc.wait()


def launch(
    params: str | Path,
    nodes: list[str] | None = None,
    composed: bool = False,
    ros_args: list[str] | None = None,
    resources: str | Path | None = None,
    log: Callable[[str], None] = print,
) -> int:
    """Run the nodes until a signal (exit 0 if all stopped cleanly) or until one dies (exit 1).

    With ``resources``, each node's CPU share and RSS are sampled once a second and written
    there as JSON when the nodes stop.
    """
    params = Path(params)
    nodes = list(nodes or NODES)
    unknown = [n for n in nodes if n not in NODES]
    if unknown:
        raise WaisError(f"unknown node(s): {', '.join(unknown)} (known: {', '.join(NODES)})")
    for name in nodes:
        read_params_file(params, name)  # a clear error now rather than a dead node later
    commands = node_commands(params, nodes, composed, ros_args or [])
    stopping = False

    def request_stop(signum: int, _frame: object) -> None:
        nonlocal stopping
        stopping = True

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    procs = {name: subprocess.Popen(argv) for name, argv in commands.items()}
    log(f"started {', '.join(f'{n} (pid {p.pid})' for n, p in procs.items())}")
    sampler = ResourceSampler({n: p.pid for n, p in procs.items()}) if resources else None
    next_sample = time.monotonic() + 1.0
    try:
        while not stopping:
            if sampler is not None and time.monotonic() >= next_sample:
                sampler.sample()
                next_sample += 1.0
            dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
            if dead:
                for name, status in dead.items():
                    log(f"{name} exited with status {status}; stopping the others")
                _stop(procs, log)
                return 1
            time.sleep(0.1)
        _stop(procs, log)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if sampler is not None:
            sampler.trace.save(resources)
    failed = {n: p.returncode for n, p in procs.items() if p.returncode != 0}
    for name, status in failed.items():
        log(f"{name} stopped with status {status}")
    return 1 if failed else 0
