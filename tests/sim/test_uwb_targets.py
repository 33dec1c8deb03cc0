"""The UWB targets on simulated recordings: the paper's chamber, the paper's room.

The recordings come from the physics (geometry, pulses, noise, the chip's leading edge, DS-TWR);
the CIRs go through uwb_node's own chain (its params from the recording's params.yaml), as
`wais run` and the node do.
"""

import numpy as np
import pytest

from wais_ros.tools.evaluation.uwb import (
    PAPER_CHAMBER,
    chamber_figures,
    range_errors,
    reflection_detection,
    uwb_truth,
)
from wais_ros.tools.sim import load_scenario, simulate
from wais_ros.tools.uwb_run import process_recording


def test_chamber_range_from_the_panel_reflection_within_3_cm(tmp_path):
    summary = simulate("uwb-chamber", 1, tmp_path / "chamber")
    figures = chamber_figures(process_recording(summary.path, summary.params_file).cirs)
    assert figures.cirs >= 95  # 30 s, a beacon every 0.3 s
    assert abs(figures.error_m) <= 0.03  # the paper: 14.6 cm
    assert figures.excess_m == pytest.approx(PAPER_CHAMBER["panel_path_m"] - 7.010, abs=0.03)
    # the paper's own reading, whole taps between the two highest peaks: 7 ns as it read
    assert figures.whole_taps == 7
    assert abs(figures.whole_tap_estimate_m - PAPER_CHAMBER["estimate_m"]) < 0.02


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    scenario = load_scenario("uwb-room")
    summary = simulate(scenario, 1, tmp_path_factory.mktemp("uwb") / "room")
    return summary, scenario, process_recording(summary.path, summary.params_file)


def test_room_los_range_error_median_within_5_cm(room):
    summary, scenario, recording = room
    truth, ranges = recording.truth, recording.ranges
    anchors, tag_pose = uwb_truth(summary.params_file)
    assert len(ranges) >= 0.95 * 6 * scenario.duration_s / 0.3
    errors = range_errors(ranges, truth, anchors, tag_pose)
    assert errors.size == len(ranges)  # every anchor surveyed, every stamp covered
    assert np.median(np.abs(errors)) <= 0.05
    assert abs(np.median(errors)) <= 0.03  # calibrated: no bias in LOS
    assert all(r.range_sigma_m > 0 for r in ranges)  # from each CIR's SNR


def test_room_wall_reflections_found_with_their_excess(room):
    _, scenario, recording = room
    figures = reflection_detection(recording.ranges, recording.truth, scenario)
    assert figures["reflections_eligible"] > 1000
    assert figures["reflection_found_rate"] >= 0.9
    assert figures["reflection_excess_error_median_m"] <= 0.10


def test_wais_run_and_eval_on_the_room(room, tmp_path):
    from wais_ros.tools.evaluation.report import evaluate, read_reference, read_run
    from wais_ros.tools.pipeline import run_pipeline

    summary, _, recording = room
    run = run_pipeline(summary.path, summary.params_file, tmp_path / "run", progress=False)
    assert run.uwb_ranges == len(recording.ranges) and run.bearings == 0
    data = read_run(tmp_path / "run")
    assert [r.range_m for r in data.uwb_ranges] == [r.range_m for r in recording.ranges]
    assert np.mean([r.reflection_excess_m.size > 0 for r in data.uwb_ranges]) > 0.9
    figures = evaluate(data, read_reference(summary.path))
    assert figures["range_error_median_m"] <= 0.05
    assert figures["bearing_median_deg"] is None
    data.uwb_ranges.clear()  # a run without UWB: the key is there, null
    assert evaluate(data, read_reference(summary.path))["range_error_median_m"] is None
