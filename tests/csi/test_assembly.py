"""Packets -> 4x4 frames (docs/INTERFACE.md, docs/FACTS.md s.3), and the capture formats."""

import struct

import numpy as np

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.pcap import CapturedPacket, PcapReader, write_pcap
from csi_node.sources import capture_frames
from tests.csi.packets import MAC, float_words, payload
from tests.csi.shared import SHARED_PCAP
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.counters import Counters
from wais_ros.core.messages import csi_from_wifi, wifi_from_frame

MS = 1_000_000


def _words(value: int) -> np.ndarray:
    """Every bin ``value`` except raw bin 0 (the DC bin, index n/2 after the fft-shift) = 1."""
    real = np.full(256, value)
    real[0] = 1
    return float_words(real, np.zeros(256), np.zeros(256), 12, 6)


def _frames(packets, **config):
    ingest = CsiIngest(CsiConfig(**config))
    stamps = [s for s, _ in packets]
    frames = ingest.packets(stamps, [p for _, p in packets]) + ingest.flush()
    return frames, ingest.counters


def test_four_cores_make_one_frame_in_wiros_layout():
    packets = [
        (
            1000 * MS + core,
            payload(_words(core + 2), core=core, stream=0, seq=7, rssi=-52, fc=0x88),
        )
        for core in range(4)
    ]
    frames, counters = _frames(packets, rx_id="radio0", frame_id="wifi")
    assert len(frames) == 1
    frame = frames[0]
    scale = 2.0**42
    for core in range(4):
        column = frame.csi[:, core, 0]
        assert column[128] == scale  # raw bin 0 (DC) sits in the middle after the fft-shift
        assert (np.delete(column, 128) == (core + 2) * scale).all()
    assert not frame.csi[:, :, 1:].any()
    assert frame.stamp_ns == 1000 * MS  # the first packet's receive time
    assert (frame.seq, frame.chan, frame.bw, frame.rx_id, frame.frame_id) == (
        7,
        106,
        80,
        "radio0",
        "wifi",
    )
    assert (frame.rssi, frame.fc, frame.mcs, frame.ap_id, frame.msg_id) == (-52, 0x88, 0, 0, 0)
    # the Wifi message holds it in Fortran order of (n_sub, n_rows, n_cols)
    msg = wifi_from_frame(RosbagsKit(), frame)
    assert (msg.n_sub, msg.n_rows, msg.n_cols) == (256, 4, 4)
    np.testing.assert_array_equal(csi_from_wifi(msg), frame.csi)
    assert msg.csi_real[256 * 3 + 5] == 5 * scale  # element sub + n_sub*rx + n_sub*n_rows*tx
    assert counters["frames"] == 1 and counters["frames_incomplete"] == 0


def test_a_missing_stream_is_zeros_and_counted_incomplete():
    full = [
        (s * 10 * MS + c, payload(_words(3), core=c, seq=s)) for s in range(3) for c in range(4)
    ]
    partial = [p for p in full if not (p[0] // (10 * MS) == 1 and p[0] % 10 == 2)]
    frames, counters = _frames(partial)
    assert [f.seq for f in frames] == [0, 1, 2]
    assert not frames[1].csi[:, 2, 0].any() and frames[1].csi[:, 3, 0].any()
    assert counters["frames_incomplete"] == 1


def test_timeout_closes_a_frame_by_packet_time():
    first = [(0, payload(_words(1), core=0, seq=1)), (1 * MS, payload(_words(1), core=1, seq=1))]
    ingest = CsiIngest(CsiConfig(frame_timeout=0.05))
    # the radio's first frame: its size is not known yet, so it waits
    assert ingest.packets([s for s, _ in first], [p for _, p in first]) == []
    assert ingest.expire(40 * MS) == []
    (frame,) = ingest.expire(51 * MS)
    assert frame.csi[:, :2, 0].all() and not frame.csi[:, 2:, :].any()
    # from now on two pairs make a complete frame, published at once
    second = [
        (60 * MS, payload(_words(1), core=0, seq=2)),
        (61 * MS, payload(_words(1), core=1, seq=2)),
    ]
    assert len(ingest.packets([s for s, _ in second], [p for _, p in second])) == 1


def test_late_packet_teaches_the_frame_size():
    ingest = CsiIngest(CsiConfig())
    send = lambda t, core, seq: ingest.packets([t * MS], [payload(_words(1), core=core, seq=seq)])  # noqa: E731
    send(0, 0, 1)
    # seq 2 closes seq 1, and as frames seem to have one pair, closes itself too...
    assert [f.seq for f in send(1, 0, 2)] == [1, 2]
    assert len(send(2, 1, 2)) == 0  # ...until a late second pair of seq 2 arrives
    assert ingest.counters.dropped() == {"late_packet": 1}
    send(3, 0, 3)
    assert len(send(4, 1, 3)) == 1  # now two pairs make the frame


def test_mac_allowlist_channel_filter_and_stable_ap_ids():
    other = bytes.fromhex("020000000001")
    packets = [(i * MS, payload(_words(1), mac=(MAC if i % 2 else other), seq=i)) for i in range(6)]
    frames, _ = _frames(packets)
    by_time = sorted(frames, key=lambda f: f.stamp_ns)
    assert [f.ap_id for f in by_time] == [0, 1, 0, 1, 0, 1]  # by first appearance of the MAC
    assert [f.msg_id for f in frames] == list(range(6))  # in publishing order
    frames, counters = _frames(packets, mac_allowlist=["18:83:BF:65:70:9F"])
    assert {f.txmac for f in frames} == {MAC} and len(frames) == 3
    assert counters.dropped() == {"mac_not_allowed": 3}
    frames, counters = _frames(packets, channels=[42])
    assert frames == [] and counters.dropped() == {"channel_not_allowed": 6}


def _pcapng(packets, linktype=1, tsresol=None) -> bytes:
    def block(kind: int, body: bytes) -> bytes:
        body += b"\0" * (-len(body) % 4)
        return struct.pack("<II", kind, len(body) + 12) + body + struct.pack("<I", len(body) + 12)

    out = block(0x0A0D0D0A, struct.pack("<IHHq", 0x1A2B3C4D, 1, 0, -1))
    options = b""
    if tsresol is not None:
        options = struct.pack("<HHB3x", 9, 1, tsresol) + struct.pack("<HH", 0, 0)
    out += block(1, struct.pack("<HHI", linktype, 0, 65535) + options)
    per_second = 10 ** (tsresol or 6)
    for stamp_ns, frame in packets:
        ticks = stamp_ns * per_second // 10**9
        out += block(
            6,
            struct.pack("<IIIII", 0, ticks >> 32, ticks & 0xFFFFFFFF, len(frame), len(frame))
            + frame,
        )
    return out


def _ethernet_frames(path):
    """(stamp, Ethernet frame) of a classic pcap written by ``write_pcap``."""
    data = path.read_bytes()
    offset, out = 24, []
    while offset < len(data):
        sec, usec, n, _ = struct.unpack_from("<IIII", data, offset)
        out.append((sec * 10**9 + usec * 1000, data[offset + 16 : offset + 16 + n]))
        offset += 16 + n
    return out


def test_pcapng_cooked_and_nanosecond_captures_read_alike(tmp_path):
    reference = [(s, p) for s, p in PcapReader(SHARED_PCAP, 5500, Counters("t"))][:20]
    frames = _ethernet_frames(SHARED_PCAP)[:20]
    variants = {}
    ng = tmp_path / "a.pcapng"
    ng.write_bytes(_pcapng(frames, tsresol=9))
    variants["pcapng"] = ng
    sll = tmp_path / "sll.pcapng"
    cooked = [(s, b"\0\0\0\1\0\6" + f[6:12] + b"\0\0" + f[12:]) for s, f in frames]
    sll.write_bytes(_pcapng(cooked, linktype=113))
    variants["sll"] = sll
    nano = tmp_path / "nano.pcap"
    body = b"".join(
        struct.pack("<IIII", s // 10**9, s % 10**9, len(f), len(f)) + f for s, f in frames
    )
    nano.write_bytes(struct.pack("<IHHiIII", 0xA1B23C4D, 2, 4, 0, 0, 65535, 1) + body)
    variants["nano"] = nano
    big = tmp_path / "be.pcap"
    body = b"".join(
        struct.pack(">IIII", s // 10**9, s % 10**9 // 1000, len(f), len(f)) + f for s, f in frames
    )
    big.write_bytes(struct.pack(">IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1) + body)
    variants["big-endian"] = big
    for name, path in variants.items():
        got = list(PcapReader(path, 5500, Counters("t")))
        assert got == reference, name
        ingest = CsiIngest(CsiConfig())
        assert len(list(capture_frames(PcapReader(path, 5500, ingest.counters), ingest))) == 20


def test_write_pcap_round_trips(tmp_path):
    packets = [CapturedPacket(10**18 + i * 1000, bytes([i]) * 40) for i in range(5)]
    path = tmp_path / "w.pcap"
    write_pcap(path, packets)
    assert list(PcapReader(path, 5500, Counters("t"))) == packets
