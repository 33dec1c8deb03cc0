"""The UWB dataset ingests (plaza, librsf, hanyang) and DecaRanging logs given what a hostile or
unlucky operator gives them (issue 15, probed after the UWB ingests came): a file cut off, bytes
that are no text, NaN and out-of-range values, a directory. Each is one clear line, or the row
is left out and counted in the ingest's notes; nothing that is no measurement is written."""

import gzip
import math
import shutil
import struct
from pathlib import Path

import gtsam
import numpy as np
import pytest

from tests.faults import LIBRSF, ROOT, SHARED_PCAP, hanyang_case
from wais_ros.core.bags.io import read_messages
from wais_ros.core.messages import odometry_from_msg
from wais_ros.core.uwb import range_from_msg
from wais_ros.tools.cli.main import main

DECARANGING = ROOT / ".." / "shared" / "data" / "uwb" / "kolakowski-2018" / "1.log.gz"


def _ingest(capsys, *args: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(["ingest", *args])
    out, err = capsys.readouterr()
    return code, out, err


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _sound(bag: Path) -> dict[str, int]:
    """Messages per topic of an ingest's output, each a measurement (finite, range >= 0)."""
    counts: dict[str, int] = {}
    for m in read_messages(bag):
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if m.topic == "/uwb/range":
            r = range_from_msg(m.msg)
            assert math.isfinite(r.range_m) and r.range_m >= 0.0
            assert math.isfinite(r.range_sigma_m) and r.range_sigma_m >= 0.0
            assert np.all(np.isfinite(r.anchor_position))
        else:
            assert np.all(np.isfinite(odometry_from_msg(m.msg).position))
    return counts


# --- libRSF ---------------------------------------------------------------------------------


def _librsf_copy(folder: Path, edit=None, gt: bytes | None = None) -> Path:
    """The Labyrinth dataset in ``folder``, its input lines through ``edit`` (fields -> fields)."""
    folder.mkdir()
    lines = LIBRSF.read_text().splitlines()
    done = False
    out = []
    for line in lines:
        fields = line.split()
        if edit is not None and not done and fields:
            changed = edit(fields)
            if changed is not None:
                fields, done = changed, True
        out.append(" ".join(fields))
    source = folder / "X_Input.txt"
    source.write_text("\n".join(out) + "\n")
    truth = LIBRSF.with_name(LIBRSF.name.replace("_Input", "_GT")).read_bytes()
    (folder / "X_GT.txt").write_bytes(truth if gt is None else gt)
    return source


def _set(kind: str, index: int, value: str):
    def edit(fields: list[str]) -> list[str] | None:
        if fields[0] != kind:
            return None
        return [*fields[:index], value, *fields[index + 1 :]]

    return edit


@pytest.mark.parametrize(
    ("edit", "topic", "reason"),
    [
        (_set("range2", 1, "nan"), "/uwb/range", "range2/bad_stamp=1"),
        (_set("range2", 1, "1e30"), "/uwb/range", "range2/bad_stamp=1"),
        (_set("range2", 2, "nan"), "/uwb/range", "bad_range=1"),
        (_set("range2", 2, "-4"), "/uwb/range", "bad_range=1"),
        (_set("range2", 3, "-1"), "/uwb/range", "bad_range_sigma=1"),
        (_set("range2", 4, "1e300"), "/uwb/range", "bad_anchor_position=1"),
        (_set("range2", 6, "1e300"), "/uwb/range", "range2/bad_anchor_id=1"),
        (_set("odom2diff", 1, "inf"), "/odom", "odom2diff/bad_stamp=1"),
        (_set("odom2diff", 5, "0"), "/odom", "odom2diff/bad_value=1"),
        (_set("odom2diff", 2, "nan"), "/odom", "odom2diff/bad_value=1"),
    ],
)
def test_librsf_rows_that_are_no_measurement_are_left_out_and_counted(
    tmp_path, capsys, edit, topic, reason
):
    whole, said = _librsf_output(tmp_path, capsys, None, "whole")
    assert "rows left out" not in said
    edited, said = _librsf_output(tmp_path, capsys, edit, "edited")
    assert f"note: rows left out: {reason}" in said
    assert _sound(edited)[topic] == _sound(whole)[topic] - 1


def _librsf_output(tmp_path: Path, capsys, edit, name: str) -> tuple[Path, str]:
    source = _librsf_copy(tmp_path / name, edit)
    bag = source.parent / "bag"
    code, out, err = _ingest(capsys, "--format", "librsf", str(source), "--out", str(bag))
    assert code == 0, err
    return bag, out


def test_librsf_cut_off_mid_line_keeps_what_came_before(tmp_path, capsys):
    source = _librsf_copy(tmp_path / "cut")
    text = source.read_text()
    end = text.index("\n", 30000) + 1
    cut = " ".join(text[end:].split("\n", 1)[0].split()[:3])  # the next line cut after 2 numbers
    source.write_text(text[:end] + cut)
    code, out, err = _ingest(
        capsys, "--format", "librsf", str(source), "--out", str(tmp_path / "b")
    )
    assert code == 0, err
    assert "rows left out: odom2diff/short_line=1" in out
    counts = _sound(tmp_path / "b")
    assert 100 < counts["/odom"] < 233 and counts["/uwb/range"] == 233


@pytest.mark.parametrize("which", ["input", "truth"])
def test_librsf_bytes_that_are_no_text_are_one_line(tmp_path, capsys, which):
    garbage = np.random.default_rng(0).bytes(3000)
    source = _librsf_copy(tmp_path / "g", gt=garbage if which == "truth" else None)
    if which == "input":
        source.write_bytes(garbage)
    code, _, err = _ingest(capsys, "--format", "librsf", str(source), "--out", str(tmp_path / "b"))
    assert code == 2 and "codec can't decode" in _one_line(err)
    assert not (tmp_path / "b").exists()


def test_librsf_with_no_sound_range_is_an_error(tmp_path, capsys):
    source = _librsf_copy(tmp_path / "nan")
    lines = [
        " ".join([*f[:2], "nan", *f[3:]]) if f and f[0] == "range2" else " ".join(f)
        for f in (line.split() for line in source.read_text().splitlines())
    ]
    source.write_text("\n".join(lines) + "\n")
    code, _, err = _ingest(capsys, "--format", "librsf", str(source), "--out", str(tmp_path / "b"))
    assert code == 2 and "no sound odom2diff and range2 lines" in _one_line(err)
    assert "bad_range=233" in err and not (tmp_path / "b").exists()


# --- Hanyang --------------------------------------------------------------------------------


def _hanyang_row(folder: Path, file: str, row: int, column: int, value: str) -> None:
    path = folder / file
    lines = path.read_text().splitlines()
    fields = lines[row].split(",")
    fields[column] = value
    lines[row] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    ("file", "column", "value", "topic", "reason"),
    [
        ("A3.csv", 6, "nan", "/uwb/range", "A3.csv/not_finite=1"),
        ("A3.csv", 6, "-5", "/uwb/range", "bad_range=1"),
        ("A3.csv", 6, "two", "/uwb/range", "A3.csv/not_finite=1"),
        ("A3.csv", 0, "1e30", "/uwb/range", "range/bad_stamp=1"),
        ("trajectory.csv", 1, "nan", "/ground_truth", "trajectory.csv/not_finite=1"),
        ("trajectory.csv", 0, "-1e12", "/ground_truth", "trajectory/bad_stamp=1"),
    ],
)
def test_hanyang_rows_that_are_no_measurement_are_left_out_and_counted(
    tmp_path, capsys, file, column, value, topic, reason
):
    case = hanyang_case(tmp_path / "case")
    _hanyang_row(case, file, 5, column, value)
    code, out, err = _ingest(capsys, "--format", "hanyang", str(case), "--out", str(tmp_path / "b"))
    assert code == 0, err
    assert f"rows left out: {reason}" in out
    whole = {"/uwb/range": 100, "/ground_truth": 50}
    assert _sound(tmp_path / "b")[topic] == whole[topic] - 1


def test_hanyang_cut_off_file_keeps_what_came_before(tmp_path, capsys):
    case = hanyang_case(tmp_path / "case")
    text = (case / "A5.csv").read_text()
    cut = text.rindex(",", 0, text.index("\n", 1000))  # the line's last field cut off
    (case / "A5.csv").write_text(text[:cut])
    code, out, err = _ingest(capsys, "--format", "hanyang", str(case), "--out", str(tmp_path / "b"))
    assert code == 0, err
    assert "rows left out: A5.csv/short_line=1" in out
    assert 50 < _sound(tmp_path / "b")["/uwb/range"] < 100


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("headers", "no range in its A<id>.csv"),
        ("anchor_id", "anchor id 1e+300 is not an anchor's number"),
        ("bytes", "codec can't decode"),
    ],
)
def test_hanyang_cases_with_nothing_to_ingest_are_one_line(tmp_path, capsys, damage, message):
    case = hanyang_case(tmp_path / "case")
    for file in ("A3.csv", "A5.csv"):
        if damage == "headers":
            head = (case / file).read_text().splitlines()[0]
            (case / file).write_text(head + "\n")
        elif damage == "anchor_id":
            _hanyang_row(case, file, 1, 2, "1e300")
        else:
            (case / file).write_bytes(b"%time\n\xff\xfe\x00garbage")
    code, _, err = _ingest(capsys, "--format", "hanyang", str(case), "--out", str(tmp_path / "b"))
    assert code == 2 and message in _one_line(err)
    assert not (tmp_path / "b").exists()


def test_hanyang_without_ground_truth_says_so(tmp_path, capsys):
    case = hanyang_case(tmp_path / "case")
    (case / "trajectory.csv").write_text("")
    code, out, err = _ingest(capsys, "--format", "hanyang", str(case), "--out", str(tmp_path / "b"))
    assert code == 0, err
    assert "note: trajectory.csv holds no ground truth" in out


# --- Plaza ----------------------------------------------------------------------------------


def _plaza_copy(folder: Path) -> Path:
    folder.mkdir()
    prefix = gtsam.findExampleDataFile("Plaza1_TD.txt")[: -len("_TD.txt")]
    for suffix in ("_DR.txt", "_TD.txt", "_.mat"):
        shutil.copy(prefix + suffix, folder / f"P{suffix}")
    return folder / "P"


@pytest.mark.parametrize("damage", ["cut", "garbage"])
def test_a_damaged_plaza_mat_file_is_one_line(tmp_path, capsys, damage):
    prefix = _plaza_copy(tmp_path / "p")
    mat = Path(f"{prefix}_.mat")
    data = mat.read_bytes()
    mat.write_bytes(data[:2000] if damage == "cut" else np.random.default_rng(1).bytes(3000))
    code, _, err = _ingest(capsys, "--format", "plaza", str(prefix), "--out", str(tmp_path / "b"))
    assert code == 2 and f"cannot read {mat}" in _one_line(err)


@pytest.mark.parametrize(
    ("line", "value", "reason"),
    [
        (4, "1e30", "TD/bad_stamp=1"),
        (4, "-4", "bad_range=1"),
        (None, None, "P_TD.txt/short_line=1"),
    ],
)
def test_plaza_rows_that_are_no_measurement_are_left_out_and_counted(
    tmp_path, capsys, line, value, reason
):
    prefix = _plaza_copy(tmp_path / "p")
    td = Path(f"{prefix}_TD.txt")
    lines = td.read_text().splitlines()
    if line is None:  # cut off in its last line
        td.write_text("\n".join(lines[:-1]) + "\n" + " ".join(lines[-1].split()[:2]))
    else:
        fields = lines[line].split()
        fields[0 if value == "1e30" else 3] = value
        lines[line] = " ".join(fields)
        td.write_text("\n".join(lines) + "\n")
    code, out, err = _ingest(capsys, "--format", "plaza", str(prefix), "--out", str(tmp_path / "b"))
    assert code == 0, err
    assert f"rows left out: {reason}" in out
    assert _sound(tmp_path / "b")["/uwb/range"] == 3529 - 1


# --- DecaRanging ----------------------------------------------------------------------------


def test_a_directory_named_as_a_decaranging_log_is_one_line(tmp_path, capsys):
    (tmp_path / "run.log").mkdir()
    out = tmp_path / "b"
    code, _, err = _ingest(capsys, str(tmp_path / "run.log"), "--out", str(out))
    assert code == 2 and "cannot read DecaRanging log" in _one_line(err)
    assert not out.exists()


# --- stamps no ROS message can hold -----------------------------------------------------------


def test_capture_records_stamped_past_2038_are_left_out_and_counted(tmp_path, capsys):
    data = bytearray(SHARED_PCAP.read_bytes())
    for k in range(10):  # pcap's seconds are uint32; a ROS stamp's are int32
        struct.pack_into("<I", data, 24 + k * (16 + 1084), 0xFFFFFFF0)
    capture = tmp_path / "far.pcap"
    capture.write_bytes(bytes(data))
    code, out, err = _ingest(capsys, str(capture), "--out", str(tmp_path / "b"))
    assert code == 0, err
    assert "/csi 283" in out and "dropped/capture/bad_stamp=10" in out


def test_a_decaranging_log_created_in_9999_is_one_line(tmp_path, capsys):
    log = tmp_path / "far.log"
    with gzip.open(DECARANGING, "rt", encoding="ascii", errors="replace") as source:
        text = source.read(400_000)
    log.write_text(text.replace("20180108-115817", "99991231-235959", 1))
    code, _, err = _ingest(capsys, str(log), "--out", str(tmp_path / "b"))
    assert code == 2 and "no UWB measurement" in _one_line(err) and "dropped/bad_stamp=" in err
    assert not (tmp_path / "b").exists()
