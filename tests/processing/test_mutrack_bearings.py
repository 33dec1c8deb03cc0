"""AP-side bearings on the muTrack captures: cores 0, 1, 3 as a 3-antenna ULA, against the survey.

The figures asserted here (with a margin) are the README's; ``python -m bench.mutrack`` adds the
calibrate-on-one-spot figure, which takes too long for a test.
"""

import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from csi_node.config import CsiConfig
from processing_node.compensation import load_compensation_dir
from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from tests.csi.shared import SHARED_DATA
from tests.processing.channel import used
from wais_ros.core.bags.io import BagWriter, read_messages
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.config import load_config
from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import CsiFrame, mac_to_str
from wais_ros.core.messages import bearing_from_msg
from wais_ros.tools.cli.ingest import ingest_capture
from wais_ros.tools.evaluation import mutrack
from wais_ros.tools.pipeline import run_pipeline

ROOT = SHARED_DATA / "wifi" / "mutrack-2022"
CONFIGS = Path(__file__).resolve().parents[2] / "config" / "datasets" / "mutrack"
C = 299_792_458.0


@pytest.fixture(scope="module")
def spots():
    logging.disable(logging.WARNING)  # uncalibrated runs warn once per estimator
    yield {ap: mutrack.processed_spots(ROOT, ap) for ap in mutrack.APS}
    logging.disable(logging.NOTSET)


def _median_errors(spots, slots, phasors_of) -> dict[str, float]:
    out = {}
    for ap, ap_spots in spots.items():
        config = mutrack.mutrack_config(slots)
        measured = mutrack.bearings_with(ap_spots, config, phasors_of(ap))
        out[ap] = float(np.median(mutrack.errors_deg(measured, ap_spots)))
    return out


def test_bearings_with_the_found_convention_beat_uncalibrated_and_mirrored(spots):
    """README figures (PCAB, D1 at six spots per AP): with the upstream offsets applied as the
    upstream code does, 21 / 18 / 24 deg; uncalibrated 31 / 84 / 16; the mirrored antenna order
    fails at every AP (the pattern that rules it out: 99 / 53 / 37)."""

    def authors(ap):
        return mutrack.authors_phasors(ROOT, ap, mutrack.AUTHORS_SIGN, mutrack.CORES)

    found = _median_errors(spots, mutrack.ANTENNA_SLOTS, authors)
    uncalibrated = _median_errors(spots, mutrack.ANTENNA_SLOTS, lambda ap: None)
    mirrored = _median_errors(spots, tuple(reversed(mutrack.ANTENNA_SLOTS)), authors)
    assert all(v <= 27.0 for v in found.values()), found
    assert np.mean(list(found.values())) < np.mean(list(uncalibrated.values())) - 15.0
    assert all(m > f + 10.0 for m, f in zip(mirrored.values(), found.values(), strict=True))
    assert min(mirrored.values()) >= 30.0


def test_three_aps_bearings_intersected_locate_the_phone(spots):
    """README figure: median position error 3.1 m over the six spots (target 0.75 m: missed,
    the bearings are 20 deg off at 3-6 m)."""
    aoas = {}
    for ap, ap_spots in spots.items():
        config = mutrack.mutrack_config(mutrack.ANTENNA_SLOTS)
        phasors = mutrack.authors_phasors(ROOT, ap, mutrack.AUTHORS_SIGN, mutrack.CORES)
        aoas[ap] = mutrack.bearings_with(ap_spots, config, phasors)
    errors = mutrack.position_errors(ROOT, aoas)
    assert errors.shape == (6,)
    assert np.median(errors) <= 3.6
    assert errors.min() <= 1.0


def test_intersection_of_bearing_lines_is_robust_to_one_wild_bearing():
    point = np.array([-0.7, 1.4])
    aoas = [mutrack.true_bearing(ap, point) for ap in mutrack.APS]
    np.testing.assert_allclose(mutrack.intersect_bearings(list(mutrack.APS), aoas), point)
    four = [*mutrack.APS, "AP5"]
    wild = [*aoas, aoas[2] + np.radians(40.0)]
    plain = mutrack.intersect_bearings(four, wild, huber_m=1e6)
    robust = mutrack.intersect_bearings(four, wild)
    assert np.linalg.norm(robust - point) < 0.5 * np.linalg.norm(plain - point)


def _ula_frame(theta: float, rows: tuple[int, ...], n_rows: int) -> CsiFrame:
    """A plane wave from ``theta`` on a 3-antenna ULA along y (5.75 cm), written into CSI rows
    ``rows`` of a frame with ``n_rows`` rows (the others empty), 2.4 GHz channel 6, 20 MHz."""
    k = used(20)
    f = (2407.0 + 5.0 * 6) * 1e6 + 312_500.0 * k
    y = np.array([1.0, 0.0, -1.0]) * mutrack.SPACING_M
    x = np.exp(2j * np.pi * f[:, None] / C * y[None, :] * np.sin(theta))
    csi = np.zeros((64, n_rows, 4), dtype=np.complex128)
    for i, row in enumerate(rows):
        csi[k + 32, row, 0] = x[:, i]
    return CsiFrame(0, b"\x02" * 6, 6, 20, csi, -40, rx_id="r")


def test_rx_chains_reads_the_antennas_from_cores_with_a_gap():
    config = mutrack.mutrack_config(mutrack.ANTENNA_SLOTS)
    theta = np.radians(-35.0)
    frames = [_ula_frame(theta, (0, 1, 3), 4) for _ in range(5)]
    for i, frame in enumerate(frames):
        frame.stamp_ns = i * 100_000_000
    bearing = BearingEstimator(config).add_batch(frames)[0]
    assert abs(np.degrees(bearing.aoa - theta)) < 0.2
    # the same array with the antennas in the other order along y reads the mirror image
    swapped = replace(config, rx_chains=[3, 1, 0])
    mirror = BearingEstimator(swapped).add_batch(frames)[0]
    assert abs(np.degrees(mirror.aoa + theta)) < 0.2
    without = BearingEstimator(replace(config, rx_chains=[]))
    assert without.add_batch(frames) == []
    assert without.counters.snapshot()["dropped/antenna_count_mismatch"] == 5
    for bad in ([0, 1], [0, 1, 1], [0, 1, -3]):
        with pytest.raises(ConfigError, match="rx_chains"):
            BearingEstimator(replace(config, rx_chains=bad))
    short = _ula_frame(theta, (0, 1, 2), 3)
    estimator = BearingEstimator(config)
    assert estimator.add(short) == []
    assert estimator.counters.snapshot()["dropped/antenna_count_mismatch"] == 1


@pytest.mark.parametrize("ap", list(mutrack.APS))
def test_shipped_dataset_config_is_the_evaluated_one(ap, tmp_path, monkeypatch):
    path = CONFIGS / f"{ap}.yaml"
    monkeypatch.chdir(tmp_path)  # its compensation files are found from any working folder
    processing = load_config(ProcessingConfig, path, "processing_node")
    evaluated = mutrack.mutrack_config(mutrack.ANTENNA_SLOTS)
    for name in ("rx_position", "rx_chains", "search_min_deg", "search_max_deg"):
        assert getattr(processing, name) == getattr(evaluated, name), name
    assert processing.min_confidence == evaluated.min_confidence
    assert processing.algo == "ula_tof"  # the better of bench.mutrack's two with these offsets
    csi = load_config(CsiConfig, path, "csi_node")
    phasors = load_compensation_dir(processing.compensation_dir, 3)[(csi.rx_id, 6)]
    expected = mutrack.authors_phasors(ROOT, ap, mutrack.AUTHORS_SIGN, mutrack.CORES)
    np.testing.assert_allclose(phasors, expected, atol=1e-12)


def test_ingest_then_run_without_odometry_gives_bearings_per_client(tmp_path):
    """``wais ingest PCAP --params AP2.yaml`` then ``wais run B --params AP2.yaml``: a
    recording without /odom gives /bearing (bearings only), one stream per phone."""
    params = CONFIGS / "AP2.yaml"
    config = load_config(CsiConfig, params, "csi_node")  # as `wais ingest --params` reads it
    bag = tmp_path / "B"
    with BagWriter(bag) as writer:
        ingest_capture(
            ROOT / "raw_trace1" / "CSI_2G_20M_AP2_tr1_loc6.pcap", config, writer, RosbagsKit()
        )
    summary = run_pipeline(bag, params, tmp_path / "O", progress=False, log=lambda _: None)
    bearings = [bearing_from_msg(m.msg) for m in read_messages(tmp_path / "O", ["/bearing"])]
    assert summary.bearings == len(bearings) >= 12 and summary.odometry == 0
    by_mac = {mac_to_str(b.txmac).upper() for b in bearings}
    assert by_mac == set(mutrack.PHONES.values())
    assert all(b.calibrated and -np.pi / 2 <= b.aoa <= np.pi / 2 for b in bearings)
