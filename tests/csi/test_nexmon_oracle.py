"""Our Nexmon decoding against csiread, the reference decoder's port (docs/FACTS.md section 4).

csiread renders nexmon_csi's ``unpack_float.c`` bit for bit. The reference's MEX entry calls
``unpack_float_acphy(nbits=10, autoscale=1, ...)``: per packet it shifts every word by one power
of two that puts the largest value in 11 bits and truncates the small words towards zero, so
its values are not exact (the shared capture: worst packet correlation 0.9999982 against exact
values). Two oracles follow from that:

- csiread as configured by default (= the reference's output): for each packet one integer
  ``k`` with ``csiread == trunc(ours * 2**k)``, component by component, the same ``k`` for the
  whole capture. That pins every mantissa bit, sign and exponent.
- csiread with its autoscale off (``_autoscale = 0``): the reference's fixed shift ``e + 42``,
  no truncation, so the issue's figures apply as worded (see :func:`_untruncated_reference`).
"""

import csiread
import numpy as np
import pytest

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.nexmon import HEADER_BYTES, RSSI_UNKNOWN, NexmonDecoder, unpack_float
from csi_node.pcap import CapturedPacket, PcapReader, write_pcap
from csi_node.sources import capture_frames
from tests.csi.packets import CHANSPEC, float_words, payload
from tests.csi.shared import SHARED_PCAP
from wais_ros.core.counters import Counters

CSIREAD_CHIP = {
    "bcm4366c0": "4366c0",
    "bcm4358": "4358",
    "bcm43455c0": "43455c0",
    "bcm4339": "4339",
}


def _reference(path, chip: str, bw: int, rssi: bool = False, autoscale: int = 1):
    cls = csiread.NexmonPull46 if rssi else csiread.Nexmon
    data = cls(str(path), chip=CSIREAD_CHIP[chip], bw=bw, if_report=False)
    # csiread leaves the RSSI build's autoscale "undetermined" (off: int32 overflow for large
    # exponents); the reference decoder autoscales, as csiread does for the plain build.
    data._autoscale = autoscale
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


def _shared_frames():
    ingest = CsiIngest(CsiConfig(source="pcap", path=str(SHARED_PCAP)))
    return list(capture_frames(PcapReader(SHARED_PCAP, 5500, ingest.counters), ingest))


#: bcm4366c0 exponent field: 6 bits, two's complement
_EXPONENT_MIN = -32
#: csiread's untruncated (autoscale off) int32 holds magnitude * 2**(e + 42) while
#: e + msb(magnitude) + 42 <= 30
_INT32_TOP = -12


def _untruncated_reference(tmp_path) -> np.ndarray:
    """csiread's values of every word of the shared capture without truncation, fft-shifted.

    With autoscale off csiread (like the reference) shifts each magnitude left by ``e + 42``
    into an int32: nothing is truncated, but ``e + msb > -12`` overflows. The capture's words
    reach ``e + msb = 2`` with exponents down to -19: a span of 21 bits where the int32 leaves
    20 above the exponent floor of -32. So csiread reads a copy of the capture in which every
    word's exponent is lowered by 14 (by 13 where 14 would pass -32), and its values are
    multiplied back by ``2**14`` or ``2**13``: exact powers of two, chosen from the raw words
    (not from our decoder).
    """
    packets = list(PcapReader(SHARED_PCAP, 5500, Counters("t")))
    words = np.array([np.frombuffer(p[HEADER_BYTES:], dtype="<u4") for _, p in packets])
    words = words.astype(np.int64)
    exponent = words & 63
    exponent = np.where(exponent >= 32, exponent - 64, exponent)
    magnitudes = ((words >> 18) | (words >> 6)) & 0x7FF  # I and Q fields without their signs
    msb = np.frexp(magnitudes.astype(np.float64))[1] - 1
    nonzero = magnitudes != 0
    lowered = np.where(exponent - 14 >= _EXPONENT_MIN, 14, 13) * nonzero
    assert (exponent - lowered >= _EXPONENT_MIN).all()
    assert (exponent + msb - lowered)[nonzero].max() <= _INT32_TOP  # no int32 overflow
    moved = (words & ~63) | ((exponent - lowered) & 63)
    copy = tmp_path / "exponents_lowered.pcap"
    write_pcap(
        copy,
        [
            CapturedPacket(stamp, p[:HEADER_BYTES] + row.astype("<u4").tobytes())
            for (stamp, p), row in zip(packets, moved, strict=True)
        ],
    )
    reference = _reference(copy, "bcm4366c0", 80, autoscale=0)
    assert reference.count == len(packets)
    return np.fft.fftshift(reference.csi * np.ldexp(1.0, lowered), axes=1)


def test_shared_pcap_decodes_to_csiread_values(tmp_path):
    """The issue's figures on every packet, against csiread's untruncated values."""
    reference = _untruncated_reference(tmp_path)
    frames = _shared_frames()
    ours = np.array([f.csi[:, 0, 0] for f in frames])
    assert ours.shape == reference.shape == (293, 256)
    for got, want in zip(ours, reference, strict=True):
        assert _correlation(got, want) >= 0.999999
    scale = np.abs(np.vdot(ours, reference)) / np.vdot(ours, ours).real  # one, capture-wide
    error = np.abs(scale * np.abs(ours) - np.abs(reference))
    assert (error <= 1e-6 * np.abs(reference)).all()
    assert (np.abs(reference) > 0).sum() > 74_000  # (359 of the 75008 words are zero)


def test_shared_pcap_is_the_reference_rendering_of_our_values():
    """csiread as configured by default = the reference's autoscaled, truncated output."""
    reference = _reference(SHARED_PCAP, "bcm4366c0", 80)
    frames = _shared_frames()
    assert len(frames) == reference.count == 293
    ref_csi = np.fft.fftshift(reference.csi, axes=1)  # csiread keeps the radio's bin order
    scales = set()
    for frame, ref in zip(frames, ref_csi, strict=True):
        scales.add(_assert_reference_rendering(frame.csi[:, 0, 0], ref))
        assert not frame.csi[:, 1:, :].any() and not frame.csi[:, 0, 1:].any()
    assert len(scales) == 1  # the reference's autoscale picks one shift for the whole capture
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


def test_decoded_batches_keep_their_values_when_the_scratch_is_reused():
    """Each batch owns its values: later decodes (the index arrays are reused) leave them be."""
    first = unpack_float(
        float_words(np.full(256, 3), np.full(256, -2), np.zeros(256), 12, 6), 12, 6
    )
    before = first.copy()
    unpack_float(
        float_words(np.full((300, 256), 7), np.ones((300, 256)), np.zeros((300, 256)), 12, 6), 12, 6
    )
    np.testing.assert_array_equal(first, before)
    assert (first == (3 - 2j) * 2.0**42).all()
