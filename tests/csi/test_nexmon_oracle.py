"""Our Nexmon decoding against csiread, the reference decoder's port (FACTS.md s.4).

csiread renders the reference ``unpack_float.c``: per packet it scales every word by one power
of two (autoscale) and truncates towards zero. Our values are exact, so the oracle relation is:
for each packet there is one integer ``k`` with ``csiread == trunc(ours * 2**k)``, component by
component, and the same ``k`` for every packet of a capture ("one global scale"). That pins
every mantissa bit, sign and exponent, including the exponent's two's-complement sign.
"""

import csiread
import numpy as np
import pytest

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.nexmon import RSSI_UNKNOWN, NexmonDecoder, unpack_float
from csi_node.pcap import CapturedPacket, PcapReader, write_pcap
from csi_node.sources import capture_frames
from tests.csi.packets import CHANSPEC, float_words, payload
from tests.csi.shared import SHARED_PCAP
from wais_ros.counters import Counters

CSIREAD_CHIP = {
    "bcm4366c0": "4366c0",
    "bcm4358": "4358",
    "bcm43455c0": "43455c0",
    "bcm4339": "4339",
}


def _reference(path, chip: str, bw: int, rssi: bool = False):
    cls = csiread.NexmonPull46 if rssi else csiread.Nexmon
    data = cls(str(path), chip=CSIREAD_CHIP[chip], bw=bw, if_report=False)
    # csiread leaves the RSSI build's autoscale "undetermined" (off: int32 overflow for large
    # exponents); the reference decoder autoscales, as csiread does for the plain build.
    data._autoscale = 1
    data.read()
    return data


def _scale_exponent(ours: np.ndarray, reference: np.ndarray) -> int:
    """The power of two csiread applied to a packet (from the largest values)."""
    return round(np.log2(np.abs(reference).max() / np.abs(ours).max()))


def _assert_reference_rendering(ours: np.ndarray, reference: np.ndarray) -> int:
    """csiread == trunc(ours * 2**k) exactly for one k; returns k."""
    k = _scale_exponent(ours, reference)
    scaled = np.ldexp(ours.real, k), np.ldexp(ours.imag, k)
    np.testing.assert_array_equal(np.trunc(scaled[0]), reference.real)
    np.testing.assert_array_equal(np.trunc(scaled[1]), reference.imag)
    return k


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(np.vdot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b))


def test_shared_pcap_decodes_to_csiread_values():
    reference = _reference(SHARED_PCAP, "bcm4366c0", 80)
    ingest = CsiIngest(CsiConfig(source="pcap", path=str(SHARED_PCAP)))
    frames = list(capture_frames(PcapReader(SHARED_PCAP, 5500, ingest.counters), ingest))
    assert len(frames) == reference.count == 293
    ref_csi = np.fft.fftshift(reference.csi, axes=1)  # csiread keeps the radio's bin order
    scales = set()
    correlations = []
    n_lossless = 0
    for frame, ref in zip(frames, ref_csi, strict=True):
        ours = frame.csi[:, 0, 0]
        k = _assert_reference_rendering(ours, ref)
        scales.add(k)
        correlations.append(_correlation(ours, ref))
        # where the reference's shift loses no bits, the magnitudes agree within 1e-6
        scaled = np.ldexp(ours.real, k) + 1j * np.ldexp(ours.imag, k)
        lossless = (scaled.real % 1 == 0) & (scaled.imag % 1 == 0) & (ref != 0)
        n_lossless += int(lossless.sum())
        rel = np.abs(np.abs(scaled[lossless]) - np.abs(ref[lossless])) / np.abs(ref[lossless])
        assert rel.max() <= 1e-6
        assert not frame.csi[:, 1:, :].any() and not frame.csi[:, 0, 1:].any()
    assert n_lossless > 5000
    assert len(scales) == 1  # one global scale for the whole capture
    # csiread's truncation of the small words is the only difference left
    assert min(correlations) > 0.99999
    assert [f.seq for f in frames] == (reference.seq >> 4).tolist()
    assert all(f.txmac == bytes(reference.src_addr[0].astype(np.uint8)) for f in frames)
    assert {f.chan for f in frames} == {int(reference.chan_spec[0]) & 0xFF} == {106}
    assert {f.bw for f in frames} == {80}
    assert {f.rssi for f in frames} == {RSSI_UNKNOWN}  # the plain header carries none
    stamps = reference.sec.astype(np.int64) * 10**9 + reference.usec.astype(np.int64) * 1000
    assert [f.stamp_ns for f in frames] == stamps.tolist()


def _synthetic(tmp_path, chip: str, bw: int, words: list[np.ndarray], rssi: int | None = None):
    packets = [
        CapturedPacket(
            1_700_000_000_000_000_000 + i * 10**6,
            payload(w, chip=chip, seq=i, chanspec=CHANSPEC[bw], rssi=rssi),
        )
        for i, w in enumerate(words)
    ]
    path = tmp_path / f"{chip}.pcap"
    write_pcap(path, packets)
    return path


@pytest.mark.parametrize(
    ("chip", "mantissa_bits", "exponent_bits"), [("bcm4366c0", 12, 6), ("bcm4358", 9, 5)]
)
def test_both_exponent_signs_match_csiread(tmp_path, chip, mantissa_bits, exponent_bits):
    """Words with negative, zero and positive exponents in one packet, as csiread reads them.

    Small mantissas keep csiread's per-packet shift lossless, so the match is exact; an
    unsigned-exponent decoder would be off by 2**(2**E) between the two signs.
    """
    rng = np.random.default_rng(7)
    n = 256
    top = 1 << (exponent_bits - 1)
    words = []
    for exponents in (
        rng.integers(-4, 5, n),
        rng.integers(-top, -top + 6, n),
        rng.integers(top - 6, top, n),
    ):
        real, imag = rng.integers(-7, 8, n), rng.integers(-7, 8, n)
        words.append(float_words(real, imag, exponents, mantissa_bits, exponent_bits))
    mixed = words[0]
    e = (mixed & ((1 << exponent_bits) - 1)).astype(np.int64)
    assert (e >= top).any() and (e < top).any() and (e > 0).any()  # both signs present
    path = _synthetic(tmp_path, chip, 80, words, rssi=-52)
    reference = _reference(path, chip, 80, rssi=True)
    batch = NexmonDecoder(chip, Counters("t")).decode(
        [0] * len(words), [p for _, p in PcapReader(path, 5500, Counters("t"))]
    )[0]
    for ours, ref in zip(batch.csi, np.fft.fftshift(reference.csi, axes=1), strict=True):
        k = _scale_exponent(ours, ref)
        np.testing.assert_array_equal(np.ldexp(ours.real, k), ref.real)
        np.testing.assert_array_equal(np.ldexp(ours.imag, k), ref.imag)
    assert batch.rssi == reference.rssi.tolist() == [-52] * 3


@pytest.mark.parametrize("chip", ["bcm43455c0", "bcm4339"])
@pytest.mark.parametrize("bw", [20, 40, 80])
def test_int16_chips_match_csiread(tmp_path, chip, bw):
    rng = np.random.default_rng(bw)
    n = round(3.2 * bw)
    pairs = rng.integers(-8192, 8192, size=(2, n, 2)).astype("<i2")
    words = [np.frombuffer(p.tobytes(), dtype="<u4") for p in pairs]
    path = _synthetic(tmp_path, chip, bw, words)
    reference = _reference(path, chip, bw)
    batch = NexmonDecoder(chip, Counters("t")).decode(
        [0, 0], [p for _, p in PcapReader(path, 5500, Counters("t"))]
    )[0]
    np.testing.assert_array_equal(batch.csi, np.fft.fftshift(reference.csi, axes=1))
    assert batch.bw == bw


def test_unpack_float_is_exact_on_every_exponent():
    """Each exponent pattern gives exactly mantissa * 2**(e + 42) (bcm4366c0, two's complement)."""
    exponents = np.arange(-32, 32)
    words = float_words(np.full(64, -1234), np.full(64, 5), exponents, 12, 6)
    values = np.fft.ifftshift(unpack_float(words, 12, 6))  # undo its fft-shift of the row
    np.testing.assert_array_equal(values.real, -1234.0 * 2.0 ** (exponents + 42))
    np.testing.assert_array_equal(values.imag, 5.0 * 2.0 ** (exponents + 42))
