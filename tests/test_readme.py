"""Every command the README shows works as written.

The ``sh`` blocks are run in order, through bash, in a scratch folder (with ``config/`` and a
``capture.pcap`` beside it, as in a checkout with a capture of one's own). Commands that run
until stopped (the nodes, ``wais launch``, ``wais record``) start in the background and get
SIGINT when the rest of their block is done; each must then exit 0. ``make`` lines are the
Makefile's own targets, run by CI (``make test``) and by hand (``make demo``, ``make bench``).
"""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PCAP = ROOT.parent / "shared" / "data" / "nexmon_bcm4366c0_80mhz_example.pcap"
DECARANGING_LOG = ROOT.parent / "shared" / "data" / "uwb" / "kolakowski-2018" / "1.log.gz"
RUNS_UNTIL_STOPPED = re.compile(
    r"^(csi_node|processing_node|wifi_graph_node|uwb_node|wais launch|wais record)\b"
)


def readme_blocks() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    return [
        [line for line in block.splitlines() if line.strip()]
        for block in re.findall(r"```sh\n(.*?)```", text, re.S)
    ]


def _command(line: str) -> str:
    return line.split("#", 1)[0].strip() if " #" in line else line.strip()


def test_make_lines_are_makefile_targets():
    targets = set(re.findall(r"^([a-z]+):", (ROOT / "Makefile").read_text(), re.M))
    for block in readme_blocks():
        for line in block:
            if line.startswith("make "):
                assert _command(line).split()[1] in targets, line


@pytest.mark.ros
def test_every_readme_command_runs(tmp_path):
    (tmp_path / "config").symlink_to(ROOT / "config")
    (tmp_path / "capture.pcap").symlink_to(PCAP)
    (tmp_path / "decaranging.log.gz").symlink_to(DECARANGING_LOG)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    ran = 0
    for block in readme_blocks():
        background: list[tuple[str, subprocess.Popen]] = []
        try:
            ran += _run_block(block, tmp_path, env, background)
        finally:
            for command, proc in reversed(background):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
                out, _ = proc.communicate(timeout=60)
                assert proc.returncode == 0, f"{command} exited {proc.returncode}:\n{out}"
                ran += 1
    assert ran >= 14


def _run_block(block: list[str], cwd: Path, env: dict, background: list) -> int:
    """Run one block's commands; those that run until stopped go to ``background``."""
    ran = 0
    for line in block:
        command = _command(line)
        if command.startswith(("make ", ". .venv/bin/activate", "export ")):
            continue
        if RUNS_UNTIL_STOPPED.match(command):
            proc = subprocess.Popen(
                ["bash", "-c", f"exec {command}"],
                cwd=cwd,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
            background.append((command, proc))
            time.sleep(3.0)
            assert proc.poll() is None, f"{command} stopped early"
            continue
        result = subprocess.run(
            ["bash", "-c", command],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert result.returncode == 0, f"{command}\n{result.stdout}\n{result.stderr}"
        ran += 1
    return ran
