"""``wais sim`` -> ``wais run`` -> ``wais eval --require`` on ``small``: the CI gate of a robot.

This is what a user's CI runs on their own bag fixtures, and what ours runs on every commit.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

WAIS = str(Path(sys.executable).parent / "wais")


def wais(*args, check: bool = False) -> subprocess.CompletedProcess:
    result = subprocess.run([WAIS, *map(str, args)], capture_output=True, text=True, timeout=300)
    if check:
        assert result.returncode == 0, result.stderr
    return result


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipeline")
    bag, out = root / "small", root / "run"
    wais("sim", "--scenario", "small", "--seed", 1, "--out", bag, check=True)
    run = wais("run", bag, "--params", bag / "params.yaml", "--out", out, "--quiet", check=True)
    return bag, out, run.stdout


def test_run_writes_every_output(small_run):
    from wais_ros.core.bags.io import topics_of

    _, out, stdout = small_run
    assert "corrected poses" in stdout
    topics = topics_of(out)
    for topic in (
        "/bearing",
        "/bearing/quality",
        "/wais/odometry",
        "/wais/path",
        "/wais/access_points",
        "/tf",
        "/wais/batch/path",
    ):
        assert topic in topics, topic


def test_eval_gate_passes_and_reports_every_interface_key(small_run, tmp_path):
    bag, out, _ = small_run
    figures_file = tmp_path / "figures.json"
    result = wais(
        "eval",
        out,
        "--reference",
        bag,
        "--json",
        figures_file,
        "--tum",
        tmp_path / "tum",
        "--require",
        "ate_median_m<=0.5",
        "bearing_median_deg<=5",
        "ap_error_median_m<=1.5",
    )
    assert result.returncode == 0, result.stdout + result.stderr
    figures = json.loads(figures_file.read_text())
    for key in (
        "ate_median_m",
        "ate_p90_m",
        "ate_rmse_m",
        "odom_ate_median_m",
        "orientation_median_deg",
        "bearing_median_deg",
        "bearing_p90_deg",
        "ap_error_median_m",
    ):
        assert isinstance(figures[key], float), key
    # The Wi-Fi graph must beat the odometry it corrects.
    assert figures["ate_median_m"] < figures["odom_ate_median_m"]
    lines = (tmp_path / "tum" / "wais_odometry.tum").read_text().splitlines()
    assert len(lines) == figures["n_poses"] and len(lines[0].split()) == 8


def test_eval_gate_fails_naming_the_figure(small_run):
    bag, out, _ = small_run
    result = wais(
        "eval", out, "--reference", bag, "--require", "ate_median_m<=0.001", "no_such_key<=1"
    )
    assert result.returncode == 1
    assert "requirement not met: ate_median_m = " in result.stderr
    assert "no_such_key: no such figure" in result.stderr


def test_run_is_deterministic(small_run, tmp_path):
    from wais_ros.core.bags.io import read_raw

    bag, out, _ = small_run
    again = tmp_path / "again"
    wais("run", bag, "--params", bag / "params.yaml", "--out", again, "--quiet", check=True)
    first = [raw for t, _, _, raw in read_raw(out) if t == "/wais/odometry"]
    second = [raw for t, _, _, raw in read_raw(again) if t == "/wais/odometry"]
    assert first == second and len(first) > 500


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "{tmp}/missing", "--out", "{tmp}/o"], "recording not found"),
        (["run", "{bag}", "--params", "{tmp}/bad.yaml", "--out", "{tmp}/o"], "not valid YAML"),
        (["eval", "{tmp}/missing", "--reference", "{bag}"], "recording not found"),
        (["eval", "{bag}", "--reference", "{bag}"], "has none of the outputs of a run"),
        (["eval", "{out}", "--reference", "{bag}", "--require", "ate<"], "requirement must"),
        (["sim", "--scenario", "nowhere", "--out", "{tmp}/s"], "nowhere"),
    ],
)
def test_bad_input_is_one_clear_line(small_run, tmp_path, args, message):
    bag, out, _ = small_run
    (tmp_path / "bad.yaml").write_text("processing_node: {ros__parameters: [")
    argv = [a.format(tmp=tmp_path, bag=bag, out=out) for a in args]
    result = wais(*argv)
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.stderr
