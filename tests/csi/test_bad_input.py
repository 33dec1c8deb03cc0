"""Bad packets, captures and parameters: each a counted drop or a clear start-up error."""

import struct

import numpy as np
import pytest

from csi_node.config import CsiConfig
from csi_node.health import Level, diagnose
from csi_node.ingest import CsiIngest
from csi_node.nexmon import NexmonDecoder
from csi_node.pcap import CapturedPacket, PcapReader, write_pcap
from csi_node.sources import BagSource, capture_frames
from tests.csi.packets import CHANSPEC, payload
from tests.csi.shared import SHARED_PCAP
from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError, WaisError
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg

DECODER_DROPS = (
    "truncated",
    "bad_length",
    "bad_magic",
    "unknown_chip",
    "unknown_chanspec",
    "n_sub_mismatch",
    "core_or_stream_out_of_range",
)


def _shared_payloads() -> list[bytes]:
    return [p for _, p in PcapReader(SHARED_PCAP, 5500, Counters("t"))]


def _accounted(counters: Counters) -> int:
    """Packets decoded plus packets dropped by the decoder (every reason)."""
    drops = sum(v for k, v in counters.dropped().items() if not k.startswith("capture/"))
    return counters["packets_decoded"] + drops


def test_fuzz_every_mutated_packet_is_decoded_or_counted():
    rng = np.random.default_rng(2026)
    good = _shared_payloads()
    mutated = []
    for i in range(12_000):
        data = bytearray(good[i % len(good)])
        kind = i % 6
        if kind == 0:  # bit flips anywhere
            for _ in range(rng.integers(1, 8)):
                pos = rng.integers(0, len(data))
                data[pos] ^= 1 << int(rng.integers(0, 8))
        elif kind == 1:  # truncated at any length
            data = data[: rng.integers(0, len(data))]
        elif kind == 2:  # random header bytes
            data[:18] = rng.integers(0, 256, 18, dtype=np.uint8).tobytes()
        elif kind == 3:  # extra bytes
            data += rng.integers(0, 256, int(rng.integers(1, 600)), dtype=np.uint8).tobytes()
        elif kind == 4:  # random chanspec / chip / csiconf fields
            struct.pack_into("<HHH", data, 12, *rng.integers(0, 1 << 16, 3).tolist())
        else:  # pure noise of a random length
            data = bytearray(rng.integers(0, 256, int(rng.integers(0, 2000)), dtype=np.uint8))
        mutated.append(bytes(data))
    counters = Counters("fuzz")
    decoder = NexmonDecoder("bcm4366c0", counters)
    batches = decoder.decode(list(range(len(mutated))), mutated)
    assert counters["packets"] == len(mutated) >= 10_000
    assert _accounted(counters) == len(mutated)
    assert sum(len(b) for b in batches) == counters["packets_decoded"]
    assert set(counters.dropped()) <= set(DECODER_DROPS)
    assert counters.dropped()["truncated"] > 0 and counters.dropped()["bad_magic"] > 0
    # the assembler takes whatever the decoder let through
    ingest = CsiIngest(CsiConfig())
    frames = [f for b in batches for f in ingest.assembler.add(b)] + ingest.flush()
    assert all(np.isfinite(f.csi).all() and f.csi.shape[1:] == (4, 4) for f in frames)


@pytest.mark.parametrize(
    ("mutate", "reason"),
    [
        (lambda p: p[:10], "truncated"),
        (lambda p: p[:-2], "bad_length"),
        (lambda p: b"\x22\x22" + p[2:], "bad_magic"),
        (lambda p: p[:16] + struct.pack("<H", 0x4366) + p[18:], "unknown_chip"),
        (lambda p: p[:16] + struct.pack("<H", 101) + p[18:], "wrong_chip/bcm43455c0"),
        (lambda p: p[:14] + struct.pack("<H", 0x006A) + p[16:], "unknown_chanspec"),
        (lambda p: p[:14] + struct.pack("<H", CHANSPEC[40]) + p[16:], "n_sub_mismatch"),
        (lambda p: p[: 18 + 512], "n_sub_mismatch"),
        (lambda p: p[:12] + struct.pack("<H", 4 << 8) + p[14:], "core_or_stream_out_of_range"),
    ],
)
def test_each_bad_packet_is_dropped_with_its_reason(mutate, reason):
    good = _shared_payloads()[0]
    counters = Counters("t")
    batches = NexmonDecoder("bcm4366c0", counters).decode([0, 1], [mutate(good), good])
    assert sum(len(b) for b in batches) == 1
    assert counters.dropped() == {reason: 1}


def test_wrong_chip_and_bandwidth_are_diagnosed():
    good = _shared_payloads()
    counters = Counters("t")
    NexmonDecoder("bcm43455c0", counters).decode([0] * len(good), good)
    level, message = diagnose(counters.snapshot(), {}, "udp")
    assert level == Level.ERROR and "bcm4366c0: set chip" in message
    level, message = diagnose({}, {}, "udp")
    assert level == Level.WARN and "no packets" in message
    forty = [payload(np.zeros(256, np.uint32), chanspec=CHANSPEC[40])] * 3
    counters = Counters("t")
    NexmonDecoder("bcm4366c0", counters).decode([0] * 3, forty)
    level, message = diagnose(counters.snapshot(), {}, "pcap")
    assert level == Level.ERROR and "check the bandwidth" in message


def test_truncated_capture_keeps_what_came_before(tmp_path):
    data = SHARED_PCAP.read_bytes()
    cut = tmp_path / "cut.pcap"
    cut.write_bytes(data[: len(data) // 2 + 7])
    ingest = CsiIngest(CsiConfig())
    frames = list(capture_frames(PcapReader(cut, 5500, ingest.counters), ingest))
    assert 100 < len(frames) < 293
    assert ingest.counters.dropped() == {"capture/truncated_record": 1}


def test_corrupt_record_length_is_skipped_counted(tmp_path):
    data = bytearray(SHARED_PCAP.read_bytes())
    record = 16 + 1084
    struct.pack_into("<I", data, 24 + 10 * record + 8, 10**8)  # 11th record claims 100 MB
    bad = tmp_path / "bad.pcap"
    bad.write_bytes(bytes(data))
    ingest = CsiIngest(CsiConfig())
    frames = list(capture_frames(PcapReader(bad, 5500, ingest.counters), ingest))
    assert len(frames) == 292  # the read resynchronises on the 12th record (test_faults_tools)
    assert ingest.counters.dropped() == {"capture/corrupt_record": 1}


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "not a pcap"),
        (b"hello world, no capture", "not a pcap"),
        (b"\xd4\xc3\xb2\xa1", "trunc"),
    ],
)
def test_not_a_capture_is_a_startup_error(tmp_path, content, message):
    path = tmp_path / "x.pcap"
    path.write_bytes(content)
    with pytest.raises(WaisError, match=message):
        PcapReader(path, 5500, Counters("t"))
    with pytest.raises(WaisError, match="cannot read capture"):
        PcapReader(tmp_path / "missing.pcap", 5500, Counters("t"))


def test_unsupported_link_type_is_a_startup_error(tmp_path):
    path = tmp_path / "wifi.pcap"
    path.write_bytes(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 127))
    with pytest.raises(WaisError, match="link type 127"):
        PcapReader(path, 5500, Counters("t"))


def test_other_traffic_in_a_capture_is_counted(tmp_path):
    path = tmp_path / "mixed.pcap"
    good = _shared_payloads()[:3]
    write_pcap(path, [CapturedPacket(i, p) for i, p in enumerate(good)])
    write_pcap(tmp_path / "dns.pcap", [CapturedPacket(9, b"dns")], port=53)
    mixed = path.read_bytes() + (tmp_path / "dns.pcap").read_bytes()[24:]
    path.write_bytes(mixed)
    ingest = CsiIngest(CsiConfig())
    frames = list(capture_frames(PcapReader(path, 5500, ingest.counters), ingest))
    assert len(frames) == 3
    assert ingest.counters.dropped() == {"capture/other_port": 1}


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"chip": "bcm9999"}, "chip: 'bcm9999'"),
        ({"source": "serial"}, "source: 'serial'"),
        ({"mac_allowlist": ["aa:bb"]}, "mac_allowlist"),
        ({"channels": [0]}, "channels: 0"),
        ({"frame_timeout": 0.0}, "frame_timeout"),
        ({"rate": -1.0}, "rate"),
        ({"port": 70000}, "port"),
        ({"source": "pcap"}, "path"),
    ],
)
def test_bad_parameters_are_named(fields, message):
    with pytest.raises(ConfigError, match=message):
        CsiIngest(CsiConfig(**fields))


def test_bag_without_csi_is_a_startup_error(tmp_path):
    bag = tmp_path / "odom_only"
    with BagWriter(bag) as writer:
        odom = OdometrySample(1, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
        writer.write("/odom", "nav_msgs/msg/Odometry", 1, odometry_msg(RosbagsKit(), odom))
    config = CsiConfig(source="bag", path=str(bag))
    with pytest.raises(WaisError, match="has no /csi"):
        BagSource(config, CsiIngest(config))
