"""The muTrack captures (3 cores 0, 1, 3 with a gap, 20 MHz, 2.4 GHz, four phones) through csi_node.

Oracles: csiread (the reference decoder's port) on the same pcaps, and the authors' own
per-client CSI (``proc_trace1``, made by their MATLAB reader from the same packets). RSSI comes
from the radiotap monitor captures beside them, matched by MAC and sequence number.
"""

import struct

import csiread
import numpy as np
import pytest

from csi_node.radiotap import RadiotapRssi, radiotap_rssi
from tests.csi.shared import SHARED_DATA
from tests.csi.test_nexmon_oracle import _assert_reference_rendering
from wais_ros.core.bags.io import read_messages
from wais_ros.core.messages import frame_from_wifi
from wais_ros.core.subcarriers import centre_frequency_hz
from wais_ros.tools.cli.main import main as wais
from wais_ros.tools.evaluation import mutrack

ROOT = SHARED_DATA / "wifi" / "mutrack-2022"
CAPTURES = [(ap, spot) for ap in mutrack.APS for spot in mutrack.CAPTURED_SPOTS]
N_FRAMES = {  # per capture, every packet of which belongs to a complete 3-core frame
    ("AP2", 3): 225,
    ("AP2", 6): 360,
    ("AP3", 3): 221,
    ("AP3", 6): 368,
    ("AP5", 3): 222,
    ("AP5", 6): 355,
}


def _capture(ap: str, spot: int):
    return ROOT / "raw_trace1" / f"CSI_2G_20M_{ap}_tr1_loc{spot}.pcap"


def _csiread(path):
    data = csiread.Nexmon(str(path), chip="4366c0", bw=20, if_report=False)
    data.read()
    return data


@pytest.mark.parametrize(("ap", "spot"), CAPTURES)
def test_frames_are_csiread_packets_of_cores_0_1_3(ap, spot):
    """Every frame: csiread's three packets of one (MAC, sequence number), core rows 0, 1, 3
    exactly as the reference renders them, row 2 (the core not wired) empty."""
    frames = [f for fs in mutrack.capture_phone_frames(_capture(ap, spot)).values() for f in fs]
    reference = _csiread(_capture(ap, spot))
    assert len(frames) == N_FRAMES[(ap, spot)]  # every capture packet is in a phone's frame
    rows = np.fft.fftshift(reference.csi, axes=1)
    stamps = reference.sec.astype(np.int64) * 10**9 + reference.usec.astype(np.int64) * 1000
    # a frame's packets arrive back to back, core 0 first; a retried frame comes twice
    assert reference.core.tolist() == [0, 1, 3] * N_FRAMES[(ap, spot)]
    first = {
        (bytes(reference.src_addr[i].astype(np.uint8)), int(stamps[i])): i
        for i in range(0, reference.count, 3)
    }
    for frame in frames:
        i = first[(frame.txmac, frame.stamp_ns)]  # the first (core 0) packet's time
        assert (reference.seq[i : i + 3] >> 4).tolist() == [frame.seq] * 3
        for offset, core in enumerate(mutrack.CORES):
            _assert_reference_rendering(frame.csi[:, core, 0], rows[i + offset])
        assert not frame.csi[:, 2, :].any() and not frame.csi[:, :, 1:].any()
        assert (frame.chan, frame.bw) == (6, 20)
    assert centre_frequency_hz(6) == 2.437e9


@pytest.mark.parametrize("ap", list(mutrack.APS))
def test_the_authors_csi_is_csiread_of_the_same_packets(ap):
    """The proc_trace1 CSI of D1 = csiread's values of the capture's F0:79:E8:2A:F2:33 frames
    (the MAC the upstream reader renames to D1's), on subcarriers -27..-2, 2..27, stamped
    with the frame's core-3 packet."""
    for spot in mutrack.CAPTURED_SPOTS:
        reference = _csiread(_capture(ap, spot))
        rows = np.fft.fftshift(reference.csi, axes=1)
        stamps = reference.sec.astype(np.int64) * 10**9 + reference.usec.astype(np.int64) * 1000
        path = ROOT / "proc_trace1" / f"D1_CSI_2G_20M_{ap}_tr1_loc{spot}.mat"
        authors = mutrack.authors_frames(path)
        ours = {f.stamp_ns: f for f in mutrack.capture_phone_frames(_capture(ap, spot))["D1"]}
        bins = mutrack.AUTHORS_SUBCARRIERS + 32
        assert len(authors) >= 0.95 * len(ours)
        for frame in authors:
            (last,) = np.flatnonzero(stamps == frame.stamp_ns)
            assert reference.core[last] == 3
            first = last - 2
            assert reference.core[first : last + 1].tolist() == [0, 1, 3]
            for row, core in zip(range(first, last + 1), mutrack.CORES, strict=True):
                np.testing.assert_array_equal(frame.csi[bins, core, 0], rows[row][bins])
            mine = ours[int(stamps[first])]
            for core in mutrack.CORES:
                _assert_reference_rendering(mine.csi[bins, core, 0], frame.csi[bins, core, 0])


@pytest.mark.parametrize("spot", mutrack.CAPTURED_SPOTS)
def test_radiotap_capture_gives_most_frames_their_rssi(spot):
    rssi = RadiotapRssi(ROOT / "raw_trace1" / f"RTH_2G_20M_tr1_loc{spot}.pcap")
    for ap in mutrack.APS:
        frames = mutrack.capture_phone_frames(_capture(ap, spot))
        for phone, phone_frames in frames.items():
            filled = [rssi.fill(f).rssi for f in phone_frames]
            known = [v for v in filled if v != 0]
            assert len(known) >= 0.5 * len(filled), (ap, phone)
            assert all(-90 <= v <= -20 for v in known)
        snapshot = rssi.counters.snapshot()
    assert snapshot["rssi_from_radiotap"] >= 0.85 * (
        snapshot["rssi_from_radiotap"] + snapshot["rssi_not_in_radiotap"]
    )


def _record(fc: int, flags: int = 0, dbm: int = -47, present: int = 0x2F) -> bytes:
    """A radiotap record: TSFT, flags, rate, channel, antenna signal, then an 802.11 header."""
    fields = struct.pack("<QBBHHb", 1, flags, 2, 2437, 0x00A0, dbm)
    header = struct.pack("<BBHHH", 0, 0, 8 + len(fields), present & 0xFFFF, present >> 16)
    head80211 = bytes([fc, 0]) + bytes(2) + bytes(6) + bytes.fromhex("f079e82af233") + bytes(6)
    return header[:8] + fields + head80211 + struct.pack("<H", 175 << 4)


def test_radiotap_record_parsing():
    mac, seq, dbm = radiotap_rssi(_record(0x88))
    assert (mac.hex(), seq, dbm) == ("f079e82af233", 175, -47)
    assert radiotap_rssi(_record(0x88, flags=0x40)) == "bad_fcs"
    assert radiotap_rssi(_record(0xC4)) == "control_frame"  # CTS: no sequence number
    assert radiotap_rssi(_record(0x88, present=0x0F)) == "no_signal_field"
    assert radiotap_rssi(b"\x00" * 6) == "short_frame"


def test_wais_ingest_takes_the_rssi_of_the_radiotap_capture(tmp_path, capsys):
    capture = _capture("AP3", 6)
    monitor = ROOT / "raw_trace1" / "RTH_2G_20M_tr1_loc6.pcap"
    out = tmp_path / "B"
    assert wais(["ingest", str(capture), "--radiotap", str(monitor), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "rssi_from_radiotap=" in printed and "OK:" in printed  # radiotap drops are its own
    frames = [frame_from_wifi(m.msg) for m in read_messages(out, ["/csi"])]
    rssi = RadiotapRssi(monitor)
    assert len(frames) == N_FRAMES[("AP3", 6)]
    assert [f.rssi for f in frames] == [rssi.table.get((f.txmac, f.seq), 0) for f in frames]
    assert sum(f.rssi != 0 for f in frames) >= 0.9 * len(frames)
