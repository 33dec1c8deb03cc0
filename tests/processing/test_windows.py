"""Per-AP windows: bounded rate, stamps from the CSI, deterministic."""

import numpy as np

from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from tests.processing.channel import moving_frames
from wifi_graph_node.config import GraphConfig

OTHER = bytes([0x02, 0, 0, 0, 0, 2])


def test_each_ap_gets_a_bearing_per_hop_stamped_at_its_window_mean():
    rng = np.random.default_rng(1)
    a = moving_frames(0.3, 100, rng, rate_hz=20.0)  # 5 s
    b = moving_frames(-2.0, 50, rng, rate_hz=10.0, mac=OTHER, t0_ns=1_000_000_007)
    frames = sorted(a + b, key=lambda f: f.stamp_ns)
    # every window, whatever its confidence: this is about the windows, not the gate
    config = ProcessingConfig(window_s=1.0, hop_s=0.5, min_packets=3, min_confidence=0.0)
    est = BearingEstimator(config)
    out = {a[0].txmac: [], OTHER: []}
    window_stamps = {a[0].txmac: [], OTHER: []}
    for f in frames:
        window_stamps[f.txmac].append(f.stamp_ns)
        for bearing in est.add(f):
            assert bearing.txmac == f.txmac
            recent = [s for s in window_stamps[f.txmac] if s > f.stamp_ns - 10**9][-40:]
            assert bearing.stamp_ns == round(np.mean(recent))
            assert bearing.n_packets == len(recent)
            assert bearing.frame_id == "wifi_radio"
            out[f.txmac].append(bearing)
    for bearings in out.values():
        stamps = np.array([x.stamp_ns for x in bearings])
        assert 8 <= len(bearings) <= 10  # 5 s at one per 0.5 s
        assert np.all(np.diff(stamps[2:]) >= 0.45e9)  # once the windows are full
        assert [x.seq for x in bearings] == list(range(len(bearings)))
    assert est.counters["bearings"] == sum(len(v) for v in out.values())


def test_a_window_needs_min_packets_and_forgets_old_ones():
    rng = np.random.default_rng(2)
    sparse = moving_frames(0.3, 10, rng, rate_hz=1.0)  # one packet per second
    est = BearingEstimator(ProcessingConfig(window_s=1.0, min_packets=2))
    assert [b for f in sparse for b in est.add(f)] == []
    est = BearingEstimator(ProcessingConfig(window_s=1.5, min_packets=2))
    bearings = [b for f in sparse for b in est.add(f)]
    assert bearings and all(b.n_packets == 2 for b in bearings)


def test_a_channel_change_starts_the_window_afresh():
    rng = np.random.default_rng(3)
    first = moving_frames(0.3, 10, rng, rate_hz=10.0, chan=42)
    second = moving_frames(0.3, 10, rng, rate_hz=10.0, chan=155, t0_ns=2_000_000_000)
    est = BearingEstimator(ProcessingConfig(min_packets=3))
    bearings = [b for f in first + second for b in est.add(f)]
    after = [b for b in bearings if b.stamp_ns >= 2_000_000_000]
    assert after and all(b.n_packets <= 10 for b in after)
    assert min(b.stamp_ns for b in after) >= 2_000_000_000 + 10**8  # only channel-155 packets


def test_windows_without_a_dominant_path_give_no_bearing_by_default():
    """A WiROS consumer reads only ``aoa``: /bearing carries the windows with a dominant path
    (the graph's own gate, 0.8), and ``min_confidence: 0`` gives every window."""
    rng = np.random.default_rng(4)
    frames = moving_frames(0.3, 40, rng, reflections=0, snr_db=30.0)
    frames += moving_frames(
        0.3, 40, rng, reflections=3, reflection_gain=1.0, snr_db=0.0, t0_ns=6 * 10**9
    )
    keep_all = BearingEstimator(ProcessingConfig(min_confidence=0.0))
    every = [b for f in frames for b in keep_all.add(f)]
    est = BearingEstimator(ProcessingConfig())
    clear = [b for f in frames for b in est.add(f)]
    assert ProcessingConfig().min_confidence == GraphConfig().min_confidence == 0.8
    assert [b for b in every if b.confidence >= 0.8] == clear
    assert 0 < len(clear) < len(every)
    assert est.counters["windows_below_min_confidence"] == len(every) - len(clear)
    assert est.counters["bearings"] == len(clear)
    # the unclear windows were the multipath half, and off by far more than the clear ones
    unclear = [b for b in every if b.confidence < 0.8]
    assert all(b.stamp_ns >= 6 * 10**9 for b in unclear)
    assert _median_error(unclear, 0.3) > 2 * _median_error(clear, 0.3)


def _median_error(bearings: list, theta: float) -> float:
    return float(np.median([abs(np.angle(np.exp(1j * (b.aoa - theta)))) for b in bearings]))
