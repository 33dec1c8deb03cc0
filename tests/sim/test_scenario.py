"""Scenario files: the shipped ones meet their descriptions; bad ones fail with one clear line."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from wais_ros.core.errors import ConfigError, WaisError
from wais_ros.tools.sim.channel import propagation_paths
from wais_ros.tools.sim.floorplan import FloorPlan
from wais_ros.tools.sim.motion import drive
from wais_ros.tools.sim.scenario import list_scenarios, load_scenario
from wais_ros.tools.sim.scenario_files import recording_digest, scenario_dir

NAMES = ["office", "office-calibrated", "calibration", "corridor", "small"]
NAMES += ["uwb-chamber", "uwb-room", "office-uwb"]


def test_every_shipped_scenario_loads_and_is_listed():
    listed = list_scenarios()
    assert sorted(listed) == sorted(NAMES)
    assert all(text and not text.startswith("(invalid") for text in listed.values())


def nlos_fractions(name: str) -> list[float]:
    sc = load_scenario(name)
    truth = drive(sc.robot, sc.duration_s, 2.0, np.random.default_rng(0))
    plan = FloorPlan.from_walls(sc.walls, sc.materials)
    return [
        float(propagation_paths(np.array(ap.position), truth.xy, plan, 0).nlos.mean())
        for ap in sc.access_points
    ]


def test_office_is_a_wais_dataset_like_run():
    sc = load_scenario("office")
    truth = drive(sc.robot, sc.duration_s, 5.0, np.random.default_rng(0))
    assert sc.duration_s >= 20 * 60 and truth.distance() >= 400.0
    assert len(sc.access_points) >= 4 and sc.odometry.model == "vio"
    assert sc.radio.hardware_seed is not None
    assert sc.floor_size == (30.0, 20.0)
    rate = sum(ap.packet_rate_hz for ap in sc.access_points)
    assert 12.0 <= rate <= 20.0  # WAIS dataset: 18061 frames / 1423 s; the paper cites 20 Hz
    nlos = nlos_fractions("office")
    assert min(nlos) > 0.05 and max(nlos) < 0.95  # some of the run is NLOS for every AP


def test_corridor_is_mostly_nlos_and_small_is_mostly_los():
    assert np.mean(nlos_fractions("corridor")) > 0.6
    assert max(nlos_fractions("small")) < 0.2
    small = load_scenario("small")
    assert small.duration_s < 60 and len(small.access_points) >= 2


def write(tmp_path: Path, changes: dict, drop: tuple = ()) -> Path:
    raw = yaml.safe_load((scenario_dir() / "small.yaml").read_text())
    for key in drop:
        raw.pop(key)
    for dotted, value in changes.items():
        node = raw
        *parents, last = dotted.split(".")
        for p in parents:
            node = node[int(p)] if p.isdigit() else node[p]
        node[int(last) if last.isdigit() else last] = value
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"floor.walls.0.to": [0, 0]}, "floor.walls[0].to: wall has zero length"),
        ({"access_points.1.position": [12.0, 1.0, 2.0]}, "access_points[1].position: .* outside"),
        ({"access_points.0.packet_rate_hz": -4}, "access_points[0].packet_rate_hz: must be > 0"),
        ({"access_points.0.bandwidth": 160}, "access_points[0].bandwidth: must be 20, 40 or 80"),
        ({"access_points.1.mac": "02:57:a1:00:05:01"}, "access_points[1].mac: .* listed twice"),
        ({"access_points.0.mac": "nope"}, "access_points[0].mac: not a MAC"),
        ({"floor.walls.4.material": "steel"}, "floor.walls[4].material: unknown material"),
        ({"robot.route": [[2.0, 1.0], [8.0, 1.0]]}, "robot.route[0]: the way to route[1] passes"),
        ({"robot.speed_range": [1.0, 0.5]}, "robot.speed_range: must be 0 < low <= high"),
        ({"duration_s": 0}, "duration_s: must be > 0"),
        ({"odometry.model": "gps"}, "odometry.model: must be one of vio, lio, wheel"),
        ({"odometry.overrides": {"nope": 1}}, "odometry.overrides: unknown drift parameter"),
        ({"radio.rx_position": [0, 0, 1]}, "radio.rx_position: must list x,y"),
        ({"radio.radio_pose": [0, 0, 0]}, "radio.radio_pose: must be a list of 6"),
        ({"radio.chip_quirks": "intel"}, "radio.chip_quirks: must be one of none, bcm4366c0"),
        ({"channel.reflection_order": 3}, "channel.reflection_order: must be 0 .*, 1 or 2"),
    ],
)
def test_invalid_scenarios_name_the_field(tmp_path, changes, message):
    path = write(tmp_path, changes)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(path)


def test_missing_sections_and_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="access_points: missing"):
        load_scenario(write(tmp_path, {}, drop=("access_points",)))
    bad = tmp_path / "broken.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scenario(bad)
    with pytest.raises(WaisError, match=r"unknown scenario 'nope' .*known: calibration"):
        load_scenario("nope")
    looped = tmp_path / "a.yaml"
    looped.write_text("extends: a\n")
    with pytest.raises(ConfigError, match="circular"):
        load_scenario(looped)


def test_user_copy_with_extends_overrides_only_what_it_says(tmp_path):
    mine = tmp_path / "mine.yaml"
    mine.write_text("extends: office\nname: mine\nduration_s: 60\nradio: {rx_id: other}\n")
    sc = load_scenario(mine)
    office = load_scenario("office")
    assert (sc.name, sc.duration_s, sc.radio.rx_id) == ("mine", 60.0, "other")
    assert sc.walls == office.walls and sc.radio.hardware_seed == office.radio.hardware_seed


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path):
    path = write(tmp_path, {"access_points.0.packet_rate_hz": -1})
    for args in (["--scenario", str(path)], ["--scenario", "nope"]):
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "wais_ros.tools.cli.main",
                "sim",
                *args,
                "--out",
                str(tmp_path / "o"),
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 2
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("wais sim: error:"), out.stderr
    listed = subprocess.run(
        [sys.executable, "-m", "wais_ros.tools.cli.main", "sim", "--list"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert listed.returncode == 0 and len(listed.stdout.strip().splitlines()) == len(NAMES)


def test_recording_digest_follows_the_scenario_and_what_it_extends(tmp_path):
    base = yaml.safe_load((scenario_dir() / "small.yaml").read_text())
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "child.yaml").write_text("extends: base\nduration_s: 30\n")
    first = recording_digest(tmp_path / "child.yaml")
    assert recording_digest(tmp_path / "child.yaml") == first
    base["floor"]["ap_mount_height"] = 2.7  # an edit of the parent changes the child's recording
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    assert recording_digest(tmp_path / "child.yaml") != first
