"""``wais launch``: the nodes as processes (or one composed process) with one params file.

The three Wi-Fi nodes by default; ``uwb_node`` too where there are UWB anchors (``--uwb``).

A small process supervisor in the spirit of ``ros2 launch``: SIGINT/SIGTERM/SIGHUP are
forwarded to every node (as one SIGINT); when one node dies the others are stopped and the exit
status says which died. The nodes run in a process group of their own, so that a terminal's
Ctrl-C reaches them once, through the launcher, and they die with it if it is killed (Linux's
parent-death signal): no node outlives its launcher holding the UDP port.
"""

import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from importlib import import_module
from pathlib import Path

from ament_index_python.packages import get_package_prefix

from wais_ros.core.config import check_params_file, parameter_specs, read_params_file
from wais_ros.core.counters import ReportingConfig
from wais_ros.core.errors import WaisError
from wais_ros.tools.resources import ResourceSampler

#: the nodes started by default: the Wi-Fi half
WIFI_NODES = ("csi_node", "processing_node", "wifi_graph_node")
#: every node a launch can start
NODES = (*WIFI_NODES, "uwb_node")
#: the radios' front ends: a parameter both declare (``source``, ``port``, ...) is each one's own
_SOURCE_NODES = {"csi_node", "uwb_node"}
STOP_TIMEOUT_S = 15.0
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_PR_SET_PDEATHSIG = 1
#: node -> (module, class) of its config dataclass
_CONFIGS = {
    "csi_node": ("csi_node.config", "CsiConfig"),
    "processing_node": ("processing_node.config", "ProcessingConfig"),
    "wifi_graph_node": ("wifi_graph_node.config", "GraphConfig"),
    "uwb_node": ("uwb_node.config", "UwbConfig"),
}
#: parameters rclpy declares on every node
_ROS_PARAMETERS = {"use_sim_time", "start_type_description_service"}


def _die_with(parent: int) -> Callable[[], None]:
    """A ``preexec_fn``: the child gets SIGINT (a clean stop) when the launcher dies."""

    def set_parent_death_signal() -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGINT)
        if os.getppid() != parent:  # the launcher died before the call took effect
            os._exit(1)

    return set_parent_death_signal


def executables_dir() -> Path:
    """Where the node executables are: ``lib/wais_ros`` of the ament prefix that holds this
    package (a colcon install, where ``ros2 run`` finds them), else beside the interpreter (pip).
    """
    beside_python = Path(sys.executable).parent
    try:
        lib = Path(get_package_prefix("wais_ros")) / "lib" / "wais_ros"
    except (LookupError, OSError):  # in no prefix on AMENT_PREFIX_PATH, or that is unset
        return beside_python
    # A pip install (not editable) registers the package in the environment's ament index too,
    # with its scripts beside the interpreter.
    return lib if lib.is_dir() else beside_python


def _declared(node: str) -> set[str]:
    """The parameter names ``node``'s config declares (the tools may know every node)."""
    module, cls = _CONFIGS[node]
    return {spec.name for spec in parameter_specs(getattr(import_module(module), cls))}


def route_overrides(nodes: list[str], ros_args: list[str]) -> list[str]:
    """``-p NAME:=VALUE`` for the nodes that declare NAME, as ``-p NODE:NAME:=VALUE`` each.

    A node refuses a parameter it does not declare (a misspelling must not pass silently), so an
    override given once to the whole launch goes to the nodes it is meant for. rclpy's own
    parameters (``use_sim_time``, ``qos_overrides.*``) and node-targeted ones pass unchanged;
    WaisError if no node declares the name, or if both radios' front ends do (csi_node's
    ``port`` is a UDP port, uwb_node's a serial device): name the node, ``-p uwb_node:port:=...``.
    """
    shared = {spec.name for spec in parameter_specs(ReportingConfig)}
    routed: list[str] = []
    args = iter(ros_args)
    for arg in args:
        if arg not in ("-p", "--param"):
            routed.append(arg)
            continue
        rule = next(args, "")
        name = rule.split(":=", 1)[0]
        if ":" in name or name in _ROS_PARAMETERS or name.startswith("qos_overrides."):
            routed += [arg, rule]
            continue
        owners = [node for node in nodes if name in _declared(node)]
        if not owners:
            raise WaisError(f"no node of this launch ({', '.join(nodes)}) has parameter '{name}'")
        if set(owners) >= _SOURCE_NODES and name not in shared:
            value = rule.split(":=", 1)[-1]
            raise WaisError(
                f"'{name}' is a parameter of both csi_node and uwb_node, each its own: say "
                f"which, -p csi_node:{name}:={value} or -p uwb_node:{name}:={value}"
            )
        for node in owners:
            routed += [arg, f"{node}:{rule}"]
    return routed


def node_commands(
    params: Path, nodes: list[str], composed: bool, ros_args: list[str]
) -> dict[str, list[str]]:
    """``{name: argv}`` of the processes to start."""
    tail = ["--ros-args", "--params-file", str(params), *route_overrides(nodes, ros_args)]
    if composed:
        argv = [sys.executable, "-m", "wais_ros.tools.ros.entry", "composed", *nodes, *tail]
        return {"composed": argv}
    bin_dir = executables_dir()
    return {name: [str(bin_dir / name), *tail] for name in nodes}


def _stop(procs: dict[str, subprocess.Popen[bytes]], log: Callable[[str], None]) -> None:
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
    nodes = list(nodes or WIFI_NODES)
    unknown = [n for n in nodes if n not in NODES]
    if unknown:
        raise WaisError(f"unknown node(s): {', '.join(unknown)} (known: {', '.join(NODES)})")
    check_params_file(params)  # a clear error now rather than a dead node later
    for name in nodes:
        read_params_file(params, name)
    commands = node_commands(params, nodes, composed, ros_args or [])
    stopping = False

    def request_stop(signum: int, _frame: object) -> None:
        nonlocal stopping
        stopping = True

    previous = {s: signal.signal(s, request_stop) for s in STOP_SIGNALS}
    procs = {
        name: subprocess.Popen(argv, process_group=0, preexec_fn=_die_with(os.getpid()))
        for name, argv in commands.items()
    }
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
        if sampler is not None and resources:
            sampler.trace.save(resources)
    # A node ended by the SIGINT it was sent (before it had set up its own handling) stopped
    # as asked.
    failed = {n: p.returncode for n, p in procs.items() if p.returncode not in (0, -signal.SIGINT)}
    for name, status in failed.items():
        log(f"{name} stopped with status {status}")
    return 1 if failed else 0
