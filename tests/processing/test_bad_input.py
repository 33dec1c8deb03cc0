"""Bad input: a counted drop or a clear start-up error, never a crash or silent corruption."""

import dataclasses
import logging

import numpy as np
import pytest

from processing_node.compensation import save_compensation
from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from tests.processing.channel import moving_frames
from wais_ros.core.errors import ConfigError


def _frames(n: int = 12, **kwargs):
    return moving_frames(0.4, n, np.random.default_rng(1), **kwargs)


def _estimator(**config) -> BearingEstimator:
    return BearingEstimator(ProcessingConfig(**config))


def _with_csi(f, csi):
    return dataclasses.replace(f, csi=csi)


@pytest.mark.parametrize(
    ("spoil", "reason"),
    [
        (
            lambda f: _with_csi(f, np.where(np.arange(256)[:, None, None] == 40, np.nan, f.csi)),
            "nonfinite_csi",
        ),
        (
            lambda f: _with_csi(f, np.where(np.arange(256)[:, None, None] == 9, np.inf, f.csi)),
            "nonfinite_csi",
        ),
        (lambda f: _with_csi(f, f.csi[:128]), "n_sub_mismatch"),
        (lambda f: _with_csi(f, f.csi[:, :3]), "antenna_count_mismatch"),
        (lambda f: _with_csi(f, f.csi * np.array([1, 1, 0, 1])[None, :, None]), "dead_antenna"),
        (lambda f: _with_csi(f, np.zeros_like(f.csi)), "no_power"),
        (
            lambda f: dataclasses.replace(f, bw=160, csi=np.ones((512, 4, 1))),
            "unsupported_bandwidth",
        ),
    ],
)
def test_spoiled_frames_are_counted_drops_and_the_rest_still_works(spoil, reason):
    frames = _frames()
    est = _estimator()
    good = [b for f in frames for b in est.add(f)]
    est = _estimator()
    mixed = []
    for f in frames:
        mixed += est.add(f)
        # a spoiled copy between the good ones, at the same instant
        assert est.add(spoil(dataclasses.replace(f, stamp_ns=f.stamp_ns))) == []
    assert est.counters.dropped() == {reason: len(frames)}
    assert [b.aoa for b in mixed] == [b.aoa for b in good]


def test_stamps_going_backwards_are_dropped_per_ap():
    frames = _frames(20)
    est = _estimator()
    for f in frames[10:]:
        est.add(f)
    for f in frames[:10]:
        assert est.add(f) == []
    assert est.counters.dropped() == {"stamp_backwards": 10}
    other = dataclasses.replace(frames[0], txmac=bytes(6))
    est.add(other)  # another AP has its own clock order
    assert est.counters.dropped() == {"stamp_backwards": 10}


def test_weak_frames_are_gated_by_rssi():
    est = _estimator(rssi_threshold=-65.0)
    assert [b for f in _frames(rssi=-70) for b in est.add(f)] == []
    assert est.counters["below_rssi_threshold"] == 12
    assert est.counters.dropped() == {}


def test_a_channel_the_array_aliases_on_is_dropped_with_a_warning(caplog):
    # a square of side 5.2 cm is a full wavelength at 5.8 GHz: bearings alias
    wide = [0.0, 0.0, 0.0, 0.052, -0.052, 0.0, -0.052, 0.052]
    caplog.set_level(logging.WARNING, "processing_node")
    est = _estimator(rx_position=wide)
    for f in _frames():
        assert est.add(f) == []
    assert est.counters.dropped() == {"array_aliases_on_channel": 12}
    assert sum("cannot tell bearing" in m for m in caplog.messages) == 1


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"rx_position": [0.0, 0.0, 1.0]}, "rx_position"),
        ({"rx_position": [0.0, 0.0, float("nan"), 1.0]}, "rx_position"),
        ({"algo": "esprit"}, "parameter 'algo' must be one of pcab, fft, music, spotfi"),
        ({"chip_quirks": "bcm9999"}, "chip_quirks"),
        ({"window_s": 0.0}, "window_s"),
        ({"min_packets": 50, "max_packets": 40}, "min_packets"),
        ({"search_min_deg": 10.0, "search_max_deg": -10.0}, "search_min_deg"),
        (
            {"rx_position": [0.0, 0.0, 0.0, 0.026, 0.0, 0.052], "search_min_deg": -170.0},
            "half plane",
        ),
        ({"compensation_dir": "/no/such/folder"}, "compensation_dir"),
    ],
)
def test_bad_configuration_is_a_clear_startup_error(config, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        _estimator(**config)


def test_compensation_files_of_the_wrong_shape_are_startup_errors(tmp_path):
    np.save(tmp_path / "radio-42.npy", np.ones((234, 3, 1), dtype=complex))
    with pytest.raises(ConfigError, match=r"shape \(234, 3, 1\), expected \(n_used_sub, 4, 1\)"):
        _estimator(compensation_dir=str(tmp_path))
    np.save(tmp_path / "radio-42.npy", np.ones((200, 4, 1), dtype=complex))
    with pytest.raises(ConfigError, match="200 subcarriers"):
        _estimator(compensation_dir=str(tmp_path))
    np.save(tmp_path / "radio-42.npy", 2 * np.ones((234, 4, 1), dtype=complex))
    with pytest.raises(ConfigError, match="unit-magnitude"):
        _estimator(compensation_dir=str(tmp_path))
    (tmp_path / "radio-42.npy").unlink()
    np.save(tmp_path / "radio.npy", np.ones((234, 4, 1), dtype=complex))
    with pytest.raises(ConfigError, match="not named"):
        _estimator(compensation_dir=str(tmp_path))


def test_a_compensation_file_for_another_bandwidth_drops_those_frames(tmp_path, caplog):
    save_compensation(tmp_path, "radio", 42, np.ones((108, 4, 1), dtype=complex))
    caplog.set_level(logging.WARNING, "processing_node")
    est = _estimator(compensation_dir=str(tmp_path))
    for f in _frames():
        assert est.add(f) == []
    assert est.counters.dropped() == {"compensation_bandwidth_mismatch": 12}
    assert sum("108 subcarriers" in m for m in caplog.messages) == 1


def test_compensation_for_a_channel_the_array_cannot_serve_is_a_startup_error(tmp_path):
    wide = [0.0, 0.0, 0.0, 0.052, -0.052, 0.0, -0.052, 0.052]
    save_compensation(tmp_path, "radio", 155, np.ones((234, 4, 1), dtype=complex))
    with pytest.raises(ConfigError, match="is for channel 155, where rx_position aliases"):
        _estimator(rx_position=wide, compensation_dir=str(tmp_path))
