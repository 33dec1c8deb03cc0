"""Faults in the tools: orphaned nodes, unwritable outputs and full disks for run and eval,
broken or foreign references, unplayable replay options (issue 15): one clear line each.
"""

import errno
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from tests.faults import (
    LIBRSF,
    ROOT,
    SHARED_PCAP,
    WAIS,
    FullDisk,
    full_disk,
    hanyang_case,
    trajectory_bag,
)
from wais_ros.core.config import write_params_with
from wais_ros.tools.cli.main import main

# --- wais launch: no orphans, a terminal's Ctrl-C is a clean stop ----------------------------

PARAMS = str(ROOT / "config" / "wais.yaml")


def _launch(folder: Path, port: int) -> subprocess.Popen:
    """``wais launch`` in a session of its own, as from a terminal (its own process group),
    csi_node on a UDP port of the test's."""
    params = write_params_with(PARAMS, folder / "params.yaml", "csi_node", port=port)
    return subprocess.Popen(
        [*WAIS, "launch", "--params", str(params)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def _node_pids(launcher: int, n: int = 3, timeout: float = 30.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(launcher)], capture_output=True)
        kids = [int(p) for p in out.stdout.split()]
        if len(kids) >= n:
            time.sleep(3.0)  # let the nodes come up fully
            assert all(_alive(k) for k in kids), "a node died at start"
            return kids
        time.sleep(0.1)
    raise AssertionError(f"launch started fewer than {n} nodes")


def _alive(pid: int) -> bool:
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text(errors="replace")
    except FileNotFoundError:
        return False


def _gone(pids: list[int], timeout: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = [p for p in pids if _alive(p)]
        if not alive:
            return True
        time.sleep(0.2)
    for p in alive:
        os.kill(p, signal.SIGKILL)  # do not leave them to the next test
    return False


@pytest.mark.ros
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGHUP])
def test_a_killed_or_hung_up_launch_takes_its_nodes_with_it(tmp_path, sig):
    proc = _launch(tmp_path, 21000 + os.getpid() % 10000 + int(sig))
    kids = _node_pids(proc.pid)
    proc.send_signal(sig)
    proc.communicate(timeout=60)
    assert _gone(kids), f"nodes left running after {sig.name} to wais launch"


@pytest.mark.ros
def test_ctrl_c_to_the_terminal_group_is_a_clean_stop(tmp_path):
    proc = _launch(tmp_path, 31000 + os.getpid() % 10000)
    kids = _node_pids(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "status" not in out and "Traceback" not in out, out
    assert _gone(kids)


# --- wais eval and wais run: unwritable outputs, broken references, another run's reference


@pytest.fixture
def run_and_reference(tmp_path):
    run = trajectory_bag(tmp_path / "run", "/wais/odometry")
    return run, trajectory_bag(tmp_path / "reference", "/ground_truth")


@pytest.mark.parametrize(
    ("option", "target", "message"),
    [
        ("--json", "/dev/full", "cannot write figures /dev/full: No space left on device"),
        ("--json", "/proc/figures.json", "cannot write figures /proc/figures.json"),
        ("--plots", "/proc/plots", "cannot write plots into /proc/plots"),
        ("--tum", "/proc/tum", "cannot write TUM trajectories into /proc/tum"),
    ],
)
def test_eval_to_an_unwritable_place_is_one_line(run_and_reference, option, target, message):
    run, reference = run_and_reference
    proc = subprocess.run(
        [*WAIS, "eval", str(run), "--reference", str(reference), option, target],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert message in proc.stderr.strip().splitlines()[-1]


def test_a_disk_that_fills_while_plotting_leaves_no_partial_plot(
    run_and_reference, tmp_path, monkeypatch, capsys
):
    from matplotlib.figure import Figure

    def half_written(self, fname, **_kwargs):
        Path(fname).write_bytes(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Figure, "savefig", half_written)
    run, reference = run_and_reference
    plots = tmp_path / "plots"
    assert main(["eval", str(run), "--reference", str(reference), "--plots", str(plots)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert list(plots.iterdir()) == []


def test_a_reference_that_does_not_overlap_the_run_is_one_line(tmp_path, capsys):
    run = trajectory_bag(tmp_path / "run", "/wais/odometry")
    reference = trajectory_bag(tmp_path / "ref", "/ground_truth", t0=10_000)
    assert main(["eval", str(run), "--reference", str(reference)]) == 2
    err = capsys.readouterr().err
    assert "do not overlap in time" in err
    assert "does not name the recording it was made from" in err  # a run without run.json


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    """Two short simulated recordings of one scenario, seeds 0 and 1, and a run of seed 0."""
    folder = tmp_path_factory.mktemp("sim")
    for seed in (0, 1):
        sim = ["sim", "--scenario", "small", "--seed", str(seed), "--duration", "8"]
        assert main([*sim, "--out", str(folder / f"s{seed}")]) == 0
    params = str(folder / "s0" / "params.yaml")
    run = ["run", str(folder / "s0"), "--params", params, "--out", str(folder / "run")]
    assert main([*run, "--quiet"]) == 0
    return folder


def test_eval_refuses_a_reference_other_than_the_runs_input(simulated, tmp_path, capsys):
    run = simulated / "run"
    capsys.readouterr()
    assert main(["eval", str(run), "--reference", str(simulated / "s1")]) == 2
    assert "is not the recording" in capsys.readouterr().err
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-r", str(simulated / "s0"), str(copy)], check=True)
    assert main(["eval", str(run), "--reference", str(copy)]) == 0  # a copy is the same


def test_a_run_that_fills_the_disk_leaves_no_output(simulated, tmp_path, monkeypatch, capsys):
    from rosbags.rosbag2 import Writer

    real_write = Writer.write

    def disk_fills(self, connection, timestamp, data):
        if sum(self.counts.values()) >= 100:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_write(self, connection, timestamp, data)

    monkeypatch.setattr(Writer, "write", disk_fills)
    out = tmp_path / "run"
    assert main(["run", str(simulated / "s0"), "--out", str(out), "--quiet"]) == 2
    assert f"cannot write recording {out}: [Errno 28] No space left" in capsys.readouterr().err
    assert not out.exists()


def test_a_run_whose_summary_does_not_fit_leaves_no_partial_summary(
    simulated, tmp_path, monkeypatch, capsys
):
    real_write_text = Path.write_text

    def full(self, text, *args, **kwargs):
        if self.name.endswith(".json"):
            real_write_text(self, text[:10])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write_text(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "run"
    assert main(["run", str(simulated / "s0"), "--out", str(out), "--quiet"]) == 2
    assert "cannot write run summary" in capsys.readouterr().err
    assert not (out / "run.json").exists()


@pytest.mark.parametrize("command", ["run", "ingest"])
def test_an_unwritable_output_is_one_line(simulated, command):
    source = str(simulated / "s0") if command == "run" else str(SHARED_PCAP)
    proc = subprocess.run(
        [*WAIS, command, source, "--out", "/proc/wais-out"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "cannot write recording /proc/wais-out" in proc.stderr


def test_non_utf8_params_and_map_files_are_one_line(simulated, tmp_path, capsys):
    params = tmp_path / "params.yaml"
    params.write_bytes(b'csi_node:\n  ros__parameters:\n    chip: "\xff\xfe"\n')
    out = str(tmp_path / "out")
    assert main(["run", str(simulated / "s0"), "--params", str(params), "--out", out]) == 2
    assert f"cannot read params file {params}: 'utf-8' codec" in capsys.readouterr().err
    ap_map = tmp_path / "map.yaml"
    ap_map.write_bytes(b"format: x\n\xff\xfe")
    params.write_text(f"wifi_graph_node:\n  ros__parameters:\n    ap_map_file: {ap_map}\n")
    assert main(["run", str(simulated / "s0"), "--params", str(params), "--out", out]) == 2
    assert f"AP map {ap_map}: cannot read it" in capsys.readouterr().err
    assert not Path(out).exists()


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--clock", "-5"], "--clock must be >= 0 Hz"),
        (["--rate", "nan"], "--rate must be positive"),
        (["--start", "-1"], "--start must be >= 0 s"),
        (["--duration", "0"], "--duration must be positive"),
    ],
)
def test_replay_options_that_cannot_be_played_are_one_line(tmp_path, capsys, option, message):
    bag = trajectory_bag(tmp_path / "bag", "/odom", n=5)
    assert main(["replay", str(bag), *option]) == 2
    assert message in capsys.readouterr().err


def test_eval_with_a_damaged_summary_or_resource_trace_is_one_line(simulated, tmp_path, capsys):
    run = tmp_path / "run"
    subprocess.run(["cp", "-r", str(simulated / "run"), str(run)], check=True)
    reference = str(simulated / "s0")
    trace = tmp_path / "trace.json"
    trace.write_text('{"nodes": ')
    assert main(["eval", str(run), "--reference", reference, "--resources", str(trace)]) == 2
    assert f"{trace} is not a resource trace" in capsys.readouterr().err
    (run / "run.json").write_text('{"frames": 3')  # cut short
    assert main(["eval", str(run), "--reference", reference]) == 2
    assert "run.json is not the summary of a run" in capsys.readouterr().err


def test_calibrate_to_an_unwritable_place_or_a_full_disk_is_one_line(tmp_path, monkeypatch, capsys):
    bag = tmp_path / "cal"
    assert main(["sim", "--scenario", "calibration", "--duration", "10", "--out", str(bag)]) == 0
    calibrate = ["calibrate", str(bag), "--params", str(bag / "params.yaml"), "--out"]
    capsys.readouterr()
    assert main([*calibrate, "/proc/wais-comp"]) == 2
    assert "cannot write compensation files into /proc/wais-comp" in capsys.readouterr().err

    def half_written(path, _array):
        Path(path).write_bytes(b"\x93NUMPY half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "save", half_written)
    out = tmp_path / "comp"
    assert main([*calibrate, str(out)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert list(out.iterdir()) == []


@pytest.mark.ros
def test_launch_with_an_unwritable_resource_trace_is_one_line():
    trace = ["--resources", "/proc/wais-trace.json"]
    proc = subprocess.Popen(
        [*WAIS, "launch", "--params", PARAMS, "--nodes", "processing_node", *trace],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    kids = _node_pids(proc.pid, n=1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "Traceback" not in err, err
    assert "cannot write resource trace /proc/wais-trace.json" in err
    assert _gone(kids)


@pytest.mark.ros
def test_replay_remapped_to_an_invalid_topic_name_is_one_line(tmp_path):
    bag = trajectory_bag(tmp_path / "bag", "/odom", n=5)
    proc = subprocess.run(
        [*WAIS, "replay", str(bag), "--remap", "/odom:=bad name"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "cannot publish /odom as 'bad name': Invalid topic name" in proc.stderr


# --- a full disk, made the way the machine allows; params files that do not fit -------------


def test_a_full_disk_is_the_same_fault_in_each_way_it_can_be_made(tmp_path):
    made = []
    for mode in FullDisk.MODES:
        try:
            with full_disk(tmp_path / mode, mode) as disk:
                out = str(disk.path / "sim")
                sim = disk.wais("sim", "--scenario", "small", "--duration", "2", "--out", out)
                proc = subprocess.run(sim, capture_output=True, text=True, timeout=300)
                left = list(disk.seen.iterdir())
        except RuntimeError:  # not allowed on this machine: the next way
            continue
        made.append(mode)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, (mode, proc.stderr)
        last = proc.stderr.strip().splitlines()[-1]
        assert f"cannot write recording {out}" in last and "No space left on device" in last
        assert left == [], mode  # nothing half-written
    assert "inject" in made and len(made) >= 1 + (os.geteuid() == 0)


def _source_args(kind: str, tmp_path: Path) -> list[str]:
    if kind == "sim":
        return ["sim", "--scenario", "uwb-chamber", "--duration", "2"]
    if kind == "hanyang":
        return ["ingest", "--format", "hanyang", str(hanyang_case(tmp_path / "case"))]
    if kind == "plaza":
        import gtsam

        prefix = gtsam.findExampleDataFile("Plaza1_TD.txt")[: -len("_TD.txt")]
        return ["ingest", "--format", "plaza", prefix]
    return ["ingest", "--format", "librsf", str(LIBRSF)]


@pytest.mark.parametrize("kind", ["sim", "hanyang", "plaza", "librsf"])
def test_a_params_file_that_does_not_fit_leaves_nothing(tmp_path, kind):
    args = _source_args(kind, tmp_path)
    reference = tmp_path / "reference"
    reference.mkdir()
    assert main([*args, "--out", str(reference / "out")]) == 0
    files = {f.name: f.stat().st_size for f in (reference / "out").iterdir()}
    marker = len("being written, or its writer failed\n")  # the INCOMPLETE marker's bytes
    room = sum(files.values()) - files["params.yaml"] + marker + files["params.yaml"] // 2
    with full_disk(tmp_path / "disk", "inject", size=room) as disk:
        out = disk.path / "out"
        proc = subprocess.run(disk.wais(*args, "--out", str(out)), capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert f"cannot write params file {out / 'params.yaml'}: No space left on device" in last
    assert list(disk.path.iterdir()) == []  # no recording without its params, no partial file
