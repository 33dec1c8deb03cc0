"""The recording: topics, types, frames, stamps, layout, params file, sizes and determinism."""

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from wais_ros.core.bags.io import read_messages, topics_of
from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import yaw_of_quaternion
from wais_ros.core.measurements import mac_from_str
from wais_ros.core.messages import aps_from_map, frame_from_wifi, odometry_from_msg
from wais_ros.core.subcarriers import centre_frequency_hz, used_bins
from wais_ros.core.time import stamp_to_ns
from wais_ros.tools.sim import load_scenario, simulate
from wais_ros.tools.sim.receiver import hardware_phase_offsets

TOPICS = {
    "/csi": "rf_msgs/msg/Wifi",
    "/odom": "nav_msgs/msg/Odometry",
    "/ground_truth": "nav_msgs/msg/Odometry",
    "/ground_truth/access_points": "rf_msgs/msg/AccessPointMap",
}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "small"
    summary = simulate("small", 7, out)
    return summary, list(read_messages(out))


def test_small_recording_topics_sizes_and_summary(small):
    summary, messages = small
    assert topics_of(summary.path) == TOPICS
    assert summary.bytes < 20e6 and summary.duration_s < 60
    assert summary.distance_m > 15.0
    counts = {t: sum(m.topic == t for m in messages) for t in TOPICS}
    assert counts["/odom"] == counts["/ground_truth"] == summary.odometry_messages
    assert counts["/odom"] == pytest.approx(20.0 * summary.duration_s, abs=2)
    assert counts["/csi"] == sum(summary.frames_per_ap.values())
    for mac, frames in summary.frames_per_ap.items():
        assert frames > 0.8 * 8.0 * summary.duration_s, mac  # 8 Hz, a few losses
    assert counts["/ground_truth/access_points"] == pytest.approx(summary.duration_s, abs=1)


def test_stamp_order_and_record_time_is_header_stamp(small):
    _, messages = small
    stamps = [m.stamp_ns for m in messages]
    assert stamps == sorted(stamps)
    assert all(stamp_to_ns(m.msg.header.stamp) == m.stamp_ns for m in messages)
    first_map = next(m for m in messages if m.topic == "/ground_truth/access_points")
    assert first_map.stamp_ns == messages[0].stamp_ns  # the AP map from the start


def test_csi_frames_follow_the_wiros_layout(small):
    _, messages = small
    frames = [frame_from_wifi(m.msg) for m in messages if m.topic == "/csi"]
    wifi = next(m.msg for m in messages if m.topic == "/csi")
    assert (wifi.n_sub, wifi.n_rows, wifi.n_cols, wifi.bw, wifi.chan, wifi.fc) == (
        256,
        4,
        1,
        80,
        42,
        0x88,
    )
    # fc is the 802.11 frame control (first byte) as WiROS fills it: every frame a QoS data
    # frame from the AP (type 2, subtype 8), never the centre frequency in MHz
    assert {f.fc for f in frames} == {0x88}
    assert {((f.fc >> 2) & 3, f.fc >> 4) for f in frames} == {(2, 8)}
    assert wifi.header.frame_id == "wifi_radio" and wifi.rx_id == "wais"
    ap_ids = {}
    for f in frames:
        ap_ids.setdefault(f.txmac, set()).add(f.ap_id)
        unused = np.setdiff1d(np.arange(256), used_bins(80))
        assert not np.any(f.csi[unused]) and np.mean(f.csi[used_bins(80)] == 0) < 0.01
        assert -90 < f.rssi < -20
    assert all(len(ids) == 1 for ids in ap_ids.values()) and len(ap_ids) == 2
    assert [f.msg_id for f in frames] == list(range(len(frames)))
    # sequence numbers per AP increase by steps of 16 (gaps where packets were lost)
    for mac in ap_ids:
        seqs = np.array([f.seq for f in frames if f.txmac == mac])
        assert np.all(np.diff(seqs) % 16 == 0) and np.all(np.diff(seqs) > 0)


def test_odometry_ground_truth_and_ap_map(small):
    _, messages = small
    odom = [odometry_from_msg(m.msg) for m in messages if m.topic == "/odom"]
    truth = [odometry_from_msg(m.msg) for m in messages if m.topic == "/ground_truth"]
    assert [o.stamp_ns for o in odom] == [t.stamp_ns for t in truth]
    assert {(o.frame_id, o.child_frame_id) for o in odom} == {("odom", "base_link")}
    assert {(t.frame_id, t.child_frame_id) for t in truth} == {("map", "base_link")}
    np.testing.assert_allclose(odom[0].position, truth[0].position)
    gap = np.linalg.norm(odom[-1].position - truth[-1].position)
    assert 0.01 < gap < 5.0  # odometry drifts: the truth is not in /odom
    cov = odom[-1].covariance
    assert np.all(np.linalg.eigvalsh(cov) > 0) and cov[0, 0] > odom[0].covariance[0, 0]
    yaws = [yaw_of_quaternion(t.orientation) for t in truth]
    assert np.ptp(yaws) > 3.0  # it turns around
    aps = aps_from_map(next(m.msg for m in messages if m.topic == "/ground_truth/access_points"))
    sc = load_scenario("small")
    assert [a.position.tolist() for a in aps] == [list(ap.position) for ap in sc.access_points]


def test_params_file_uses_only_existing_parameter_names(small):
    summary, _ = small
    params = yaml.safe_load(summary.params_file.read_text())
    assert summary.params_file == summary.path / "params.yaml"
    assert params == {
        "csi_node": {"ros__parameters": {"rx_id": "wais"}},
        "processing_node": {
            "ros__parameters": {
                "rx_position": [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019],
                "chip_quirks": "none",
                "rssi_threshold": -65.0,
            }
        },
        "wifi_graph_node": {
            # ap_height: the scenario's ap_mount_height (2.4 m) above the radio (0.3 m up)
            "ros__parameters": {"radio_pose": [0.05, 0.0, 0.3, 0.0, 0.0, 0.0], "ap_height": 2.1}
        },
    }
    from processing_node.config import ProcessingConfig
    from wais_ros.core.config import load_config
    from wifi_graph_node.config import GraphConfig

    assert (
        load_config(ProcessingConfig, summary.params_file, "processing_node").chip_quirks == "none"
    )
    assert load_config(GraphConfig, summary.params_file, "wifi_graph_node").radio_pose[2] == 0.3


def test_mcap_library_reads_the_recording(small):
    summary, _ = small
    with open(summary.path / "small.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        seen = {}
        for _, channel, _, decoded in reader.iter_decoded_messages():
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if channel.topic == "/csi" and seen["/csi"] == 1:
                assert len(decoded.csi_real) == 256 * 4
    assert set(seen) == set(TOPICS)


def test_same_seed_same_bytes_other_seed_other_run(tmp_path):
    a = simulate("small", 5, tmp_path / "a" / "rec", duration_s=4.0)
    b = simulate("small", 5, tmp_path / "b" / "rec", duration_s=4.0)
    c = simulate("small", 6, tmp_path / "c" / "rec", duration_s=4.0)
    assert a.duration_s == 4.0
    for name in ("rec.mcap", "metadata.yaml", "params.yaml"):
        assert (a.path / name).read_bytes() == (b.path / name).read_bytes()
    assert (a.path / "rec.mcap").read_bytes() != (c.path / "rec.mcap").read_bytes()


def test_sqlite3_and_ros1_recordings(tmp_path):
    sq = simulate("small", 1, tmp_path / "sq", storage="sqlite3", duration_s=3.0)
    assert (sq.path / "sq.db3").exists() and topics_of(sq.path) == TOPICS
    r1 = simulate("small", 1, tmp_path / "wais", ros1=True, duration_s=3.0)
    assert r1.path == tmp_path / "wais.bag" and r1.params_file == tmp_path / "wais.params.yaml"
    assert topics_of(r1.path) == TOPICS
    msgs = list(read_messages(r1.path, ["/csi", "/odom"]))
    wifi = next(m.msg for m in msgs if m.topic == "/csi")
    assert wifi.n_rows == 4 and len(wifi.csi_real) == 256 * 4
    assert hasattr(next(m.msg for m in msgs if m.topic == "/odom").header, "seq")
    with pytest.raises(Exception, match="already exists"):
        simulate("small", 1, tmp_path / "wais.bag", ros1=True, duration_s=3.0)


def pcab_bearing(csi: np.ndarray, positions: np.ndarray, freq: float) -> float:
    """Principal eigenvector and a steering scan, written from the WAIS paper Section 5.1."""
    _, v = np.linalg.eigh(csi.T @ csi.conj())
    grid = np.radians(np.arange(-180.0, 180.0, 0.25))
    k = 2 * np.pi * freq / 299_792_458.0
    phase = k * (np.outer(np.cos(grid), positions[:, 0]) + np.outer(np.sin(grid), positions[:, 1]))
    return float(grid[np.argmax(np.abs(np.exp(-1j * phase) @ v[:, -1]))])


@pytest.mark.parametrize("bw", [80, 40, 20])
def test_recorded_csi_points_at_the_true_ap_through_the_radio_pose(tmp_path, bw):
    """End to end: bearings from /csi agree with the truth seen from the rotated radio frame."""
    yaw = 1.2
    mine = tmp_path / "mine.yaml"
    mine.write_text(
        f"extends: small\nradio: {{radio_pose: [0.2, 0.1, 0.3, 0.0, 0.0, {yaw}]}}\n"
        "access_points:\n"
        f"  - {{mac: '02:57:a1:00:05:01', position: [1.5, 6.8, 2.4], bandwidth: {bw}}}\n"
        f"  - {{mac: '02:57:a1:00:05:02', position: [8.8, 1.2, 2.4], bandwidth: {bw}}}\n"
    )
    summary = simulate(mine, 2, tmp_path / "rec", duration_s=8.0)
    messages = list(read_messages(summary.path))
    truth = [odometry_from_msg(m.msg) for m in messages if m.topic == "/ground_truth"]
    stamps = np.array([t.stamp_ns for t in truth])
    positions = np.array([[0.0, 0.0], [0.0, 0.019], [-0.019, 0.0], [-0.019, 0.019]])
    aps = {mac_from_str(ap.mac): np.array(ap.position) for ap in load_scenario(mine).access_points}
    errors = []
    for m in messages:
        if m.topic != "/csi":
            continue
        f = frame_from_wifi(m.msg)
        assert f.csi.shape == ({80: 256, 40: 128, 20: 64}[bw], 4, 1)
        t = truth[int(np.clip(np.searchsorted(stamps, f.stamp_ns), 0, len(truth) - 1))]
        heading = yaw_of_quaternion(t.orientation)
        c, s = np.cos(heading), np.sin(heading)
        radio_xy = t.position[:2] + np.array([c * 0.2 - s * 0.1, s * 0.2 + c * 0.1])
        to_ap = aps[f.txmac][:2] - radio_xy
        expected = np.arctan2(to_ap[1], to_ap[0]) - heading - yaw
        est = pcab_bearing(f.csi[used_bins(bw), :, 0], positions, centre_frequency_hz(f.chan))
        errors.append(abs(np.angle(np.exp(1j * (est - expected)))))
    assert len(errors) > 50  # 2 APs at the default 4 Hz for 8 s
    assert np.degrees(np.median(errors)) < 8.0


def test_office_and_office_calibrated_differ_only_by_the_hardware_offsets(tmp_path):
    runs = [simulate(n, 4, tmp_path / n, duration_s=3.0) for n in ("office", "office-calibrated")]
    odom = [[m.msg for m in read_messages(r.path, ["/odom"])] for r in runs]
    assert [o.pose.pose.position.x for o in odom[0]] == [o.pose.pose.position.x for o in odom[1]]
    frames = [[frame_from_wifi(m.msg) for m in read_messages(r.path, ["/csi"])] for r in runs]
    assert len(frames[0]) == len(frames[1]) > 20
    comp = np.conj(hardware_phase_offsets(4366, 42, 80, 4))
    for raw, calibrated in zip(*frames, strict=True):
        fixed = raw.csi[used_bins(80), :, 0] * comp
        np.testing.assert_allclose(fixed, calibrated.csi[used_bins(80), :, 0], atol=1.5)


def test_unwritable_output_is_a_clear_error(tmp_path):
    with pytest.raises(WaisError, match=r"cannot write (recording )?/proc/wais-sim"):
        simulate("small", 1, "/proc/wais-sim", duration_s=1.0)
    nested = simulate("small", 1, tmp_path / "a" / "b" / "run", ros1=True, duration_s=1.0)
    assert nested.path.is_file()
