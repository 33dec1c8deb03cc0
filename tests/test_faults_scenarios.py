"""A broken scenario file for ``wais sim``: one line naming the file and where (line, column),
exit 2, nothing written (issue 15)."""

import pytest

from tests.faults import ROOT
from wais_ros.tools.cli.main import main

SMALL = (ROOT / "config" / "scenarios" / "small.yaml").read_text()


@pytest.mark.parametrize(
    "text, said",
    [
        ("name: x\nwalls: [1, 2\nfoo: bar\n", "expected ',' or ']', but got ':' (line 3, column 4"),
        ("name: x\n  bad: indent\n", "mapping values are not allowed here (line 2, column 6)"),
        ("name: x\n\tz: 1\n", "character '\\t' that cannot start any token (line 2, column 1)"),
        (SMALL.replace("robot:\n", "robot: {\n", 1), "(line "),
    ],
)
def test_a_scenario_that_is_not_yaml_is_one_line_with_its_line_and_column(
    tmp_path, capsys, text, said
):
    scenario = tmp_path / "broken.yaml"
    scenario.write_text(text)
    out = tmp_path / "out"
    assert main(["sim", "--scenario", str(scenario), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"wais sim: error: {scenario}: not valid YAML: ") and said in err, err
    assert ", column " in err and not out.exists()


def test_a_scenario_that_is_not_text_is_one_line(tmp_path, capsys):
    scenario = tmp_path / "binary.yaml"
    scenario.write_bytes(b"\xff\xfe name: x\n")
    assert main(["sim", "--scenario", str(scenario), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{scenario}: cannot read: 'utf-8' codec" in err, err


def test_a_broken_file_a_scenario_extends_is_named(tmp_path, capsys):
    (tmp_path / "base.yaml").write_text("name: base\nfloor: [\n")
    child = tmp_path / "child.yaml"
    child.write_text("extends: base\nduration_s: 5\n")
    assert main(["sim", "--scenario", str(child), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{tmp_path / 'base.yaml'}: not valid YAML" in err, err
