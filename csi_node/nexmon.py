"""Nexmon CSI UDP payloads -> complex CSI per (core, stream), in batches (docs/FACTS.md s.4).

One UDP payload is an 18-byte header and ``n_sub`` little-endian uint32 words of CSI for one
(rx core, spatial stream) pair of one received frame. Two header layouts exist, both 18 bytes:

- plain build: magic ``11 11 11 11`` (uint32), MAC, seq, csiconf, chanspec, chip; no RSSI;
- RSSI build (nexmon_csi pull 46 and its forks): magic ``11 11`` (uint16), int8 RSSI, uint8 frame
  control, then the same fields from the MAC on. A plain header read as this layout would say
  +17 dBm, which no receiver reports, so the four-byte magic decides the layout.

Byte order, settled on ``shared/data/nexmon_bcm4366c0_80mhz_example.pcap``: every uint16 header
field is little-endian there. The sequence field read little-endian steps by 16 from packet to
packet (its low 4 bits hold the fragment number), the chanspec reads 0xe06a (low byte = channel
106, bits 11-13 = 4 = 80 MHz) and the chip field reads 106, nexmon's CHIP_VER_BCM4366c0; read
big-endian, none of the three makes sense. So ``csiconf`` is little-endian too. Its two bytes
are both 0 in that capture (core 0, stream 0 only), so which byte carries core and stream
follows the firmware: nexmon_csi's extractor forwards the bcm4366c0 ucode's ``csiconf`` as is,
and on that chip the core sits in bits 8-10 and the stream in bits 11-13, i.e. the HIGH byte,
as WiROS reads it on 4-antenna RT-AC86U radios (``(v >> 8) & 3``, ``(v >> 11) & 3``). For the
other chips the extractor writes ``(cfg >> 8) & 0x3f`` itself: core in bits 0-2, stream in bits
3-5, the LOW byte (as csiread reads every chip).

Packed floats (bcm4366c0: 12-bit I/Q fields and a 6-bit exponent; bcm4358: 9-bit and 5-bit)
follow nexmon's reference ``unpack_float.c``: each field is a sign bit and an (M-1)-bit
magnitude, and the exponent is **two's complement**. We return ``mantissa * 2**(e + offset)``
with the reference's offset ``nbits + 2**(E-1)`` (42 for bcm4366c0): exactly the reference's
value without its per-packet autoscale and integer truncation, so relative magnitudes across
subcarriers, cores and packets are kept. bcm43455c0 and bcm4339 send int16 real, int16 imag.
"""

import threading
from dataclasses import dataclass
from functools import cache

import numpy as np

from wais_ros.core.counters import Counters

HEADER_BYTES = 18
PLAIN_MAGIC = 0x11111111
RSSI_MAGIC = 0x1111
#: Wifi.rssi of frames whose header variant carries no RSSI (the plain nexmon build)
RSSI_UNKNOWN = 0
#: chanspec bits 11-13 -> bandwidth in MHz (Broadcom d11ac chanspec: 2, 3, 4 = 20, 40, 80)
_BW_BY_CODE = np.array([0, 0, 20, 40, 80, 0, 0, 0], dtype=np.int64)
#: the reference decoder's number of integer bits for the largest value of a packet
_REFERENCE_NBITS = 10


@dataclass(frozen=True)
class ChipFormat:
    """How one chip packs its CSI words and which header bits carry core and stream."""

    name: str
    #: the ``chip`` header field, nexmon's CHIP_VER_* number
    nexmon_id: int
    #: packed float field widths (sign included) and exponent width; 0 for int16 pairs
    mantissa_bits: int
    exponent_bits: int
    #: shift of the 3-bit core and 3-bit stream fields in ``csiconf``
    core_shift: int
    stream_shift: int

    @property
    def packed_float(self) -> bool:
        return self.mantissa_bits > 0


CHIPS = {
    "bcm4366c0": ChipFormat("bcm4366c0", 106, 12, 6, 8, 11),
    "bcm4358": ChipFormat("bcm4358", 3, 9, 5, 0, 3),
    "bcm43455c0": ChipFormat("bcm43455c0", 101, 0, 0, 0, 3),
    "bcm4339": ChipFormat("bcm4339", 1, 0, 0, 0, 3),
}
_CHIP_BY_ID = {c.nexmon_id: c.name for c in CHIPS.values()}


def chip_format(name: str) -> ChipFormat:
    """The format of a chip by name; ValueError naming the supported ones."""
    try:
        return CHIPS[name]
    except KeyError:
        raise ValueError(f"unknown chip '{name}' (supported: {', '.join(CHIPS)})") from None


def _dtype(n_words: int) -> np.dtype:
    return np.dtype(
        [
            ("magic", "<u2"),
            ("rssi", "i1"),
            ("fc", "u1"),
            ("mac", "u1", (6,)),
            ("seq", "<u2"),
            ("csiconf", "<u2"),
            ("chanspec", "<u2"),
            ("chip", "<u2"),
            ("words", "<u4", (n_words,)),
        ]
    )


@cache
def _float_table(mantissa_bits: int, exponent_bits: int) -> np.ndarray:
    """Value of every (sign+magnitude field, exponent) bit pattern, indexed ``field << E | e``.

    ``2**(M+E)`` entries (2 MB for bcm4366c0): one look-up per component replaces the sign,
    magnitude and exponent arithmetic.
    """
    magnitude = np.arange(1 << (mantissa_bits - 1), dtype=np.float64)
    signed = np.concatenate([magnitude, 0.0 - magnitude + 0.0])  # +0.0, never -0.0
    raw = np.arange(1 << exponent_bits)
    exponent = np.where(raw >= 1 << (exponent_bits - 1), raw - (1 << exponent_bits), raw)
    scale = np.ldexp(1.0, exponent + _REFERENCE_NBITS + (1 << (exponent_bits - 1)))
    table: np.ndarray = (signed[:, None] * scale[None, :]).reshape(-1)
    table.setflags(write=False)
    return table


#: per thread: the index arrays of the last decode, kept for the next (see :class:`FloatUnpacker`)
_scratch = threading.local()


def _scratch_arrays(size: int) -> tuple[np.ndarray, np.ndarray]:
    """uint32 ``(3, size)`` and intp ``(2 * size,)`` work arrays of this thread, grown as needed."""
    words = getattr(_scratch, "words", None)
    if words is None or words.shape[1] < size:
        _scratch.words = np.empty((3, size), dtype=np.uint32)
        _scratch.index = np.empty(2 * size, dtype=np.intp)
    return _scratch.words, _scratch.index


class FloatUnpacker:
    """Packed-float CSI words (uint32 rows) -> complex128 rows, fft-shifted, exactly.

    value = (+-I + j*(+-Q)) * 2**(e + nbits + 2**(E-1)), with ``e`` the two's-complement exponent
    (the reference ``unpack_float.c`` scale when its autoscale is off): integers times powers of
    two, so no rounding. The low ``M+E`` bits of a word are the Q field and the exponent, so they
    index the value table as they are; the I field is moved down next to the exponent.

    Memory costs more than the arithmetic here: a fresh array of 128 KB or more comes from
    ``mmap`` and costs a page fault per 4 KB, on this machine about as much as decoding the
    256 words in it. So the index arrays (2.5 times the size of the values) are kept per
    thread from call to call: a batch of 256 packets of 256 bins decodes 3x faster.
    """

    def __init__(self, mantissa_bits: int, exponent_bits: int) -> None:
        self.table = _float_table(mantissa_bits, exponent_bits)
        self.shift = np.uint32(mantissa_bits)
        self.exponent_mask = np.uint32((1 << exponent_bits) - 1)
        self.low_mask = np.uint32((1 << (mantissa_bits + exponent_bits)) - 1)
        self.real_mask = np.uint32(int(self.low_mask) ^ int(self.exponent_mask))

    def __call__(self, words: np.ndarray) -> np.ndarray:
        w = np.asarray(words, dtype=np.uint32)
        if w.ndim == 1:
            row: np.ndarray = self(w[None])[0]
            return row
        n_rows, n_bins = w.shape
        size = n_rows * n_bins
        work, flat_index = _scratch_arrays(size)
        shifted, real, imag = (a[:size].reshape(n_rows, n_bins) for a in work)
        half = n_bins // 2  # fft-shift: bin n/2 (the most negative) first
        shifted[:, : n_bins - half] = w[:, half:]
        shifted[:, n_bins - half :] = w[:, :half]
        # interleaved (real, imag) table indices
        index = flat_index[: 2 * size].reshape(n_rows, n_bins, 2)
        np.right_shift(shifted, self.shift, out=real)
        np.bitwise_and(real, self.real_mask, out=real)
        np.bitwise_and(shifted, self.exponent_mask, out=imag)
        np.bitwise_or(real, imag, out=index[:, :, 0])
        np.bitwise_and(shifted, self.low_mask, out=index[:, :, 1])
        out = np.empty((n_rows, n_bins), dtype=np.complex128)
        self.table.take(index.reshape(-1), out=out.view(np.float64).reshape(-1), mode="wrap")
        return out


def unpack_float(words: np.ndarray, mantissa_bits: int, exponent_bits: int) -> np.ndarray:
    """Packed-float words -> complex128 rows, fft-shifted, exactly (see :class:`FloatUnpacker`)."""
    return FloatUnpacker(mantissa_bits, exponent_bits)(words)


def _fftshift_halves(n: int) -> tuple[tuple[slice, slice], tuple[slice, slice]]:
    """(source, destination) column slices that fft-shift ``n`` bins (index 0 most negative)."""
    half = n // 2
    return (slice(half, n), slice(0, n - half)), (slice(0, half), slice(n - half, n))


def unpack_int16(words: np.ndarray) -> np.ndarray:
    """int16 CSI words -> complex128 rows, fft-shifted: real in the first two bytes, imaginary
    in the next two (as the reference MATLAB reader and csiread read them)."""
    w = np.atleast_2d(np.asarray(words, dtype="<u4"))
    pairs = np.ascontiguousarray(w).view("<i2").reshape((*w.shape, 2))
    out = np.empty(w.shape, dtype=np.complex128)
    for src, dst in _fftshift_halves(w.shape[1]):
        out[:, dst] = pairs[:, src, 0] + 1j * pairs[:, src, 1]
    return out.reshape(np.shape(words))


@dataclass
class PacketBatch:
    """Decoded packets of one bandwidth, in arrival order (one row per UDP packet)."""

    stamp_ns: list[int]
    txmac: list[bytes]
    #: the 802.11 sequence number (the header's 16-bit field without its 4 fragment bits)
    seq: list[int]
    core: list[int]
    stream: list[int]
    chan: list[int]
    rssi: list[int]
    fc: list[int]
    bw: int
    #: complex128 ``(n_packets, n_sub)``, fft-shifted (index 0 = most negative subcarrier)
    csi: np.ndarray

    def __len__(self) -> int:
        return len(self.stamp_ns)


#: bytes of decoded CSI per batch (256 packets of 256 bins): bounds the memory of a batch and
#: of the per-thread scratch of :class:`FloatUnpacker`
BATCH_CSI_BYTES = 1024 * 1024


def rows_per_batch(payload_bytes: int) -> int:
    """How many payloads of this size one batch decodes (:data:`BATCH_CSI_BYTES`)."""
    n_words = max(1, (payload_bytes - HEADER_BYTES) // 4)
    return max(1, BATCH_CSI_BYTES // (16 * n_words))


class NexmonDecoder:
    """Decodes batches of Nexmon UDP payloads of one chip; every rejected payload is counted."""

    def __init__(self, chip: str, counters: Counters) -> None:
        self.chip = chip_format(chip)
        self.counters = counters
        self._float = (
            FloatUnpacker(self.chip.mantissa_bits, self.chip.exponent_bits)
            if self.chip.packed_float
            else None
        )

    def decode(self, stamps_ns: list[int], payloads: list[bytes]) -> list[PacketBatch]:
        """The valid packets among ``payloads``, as batches of runs of equal length, in order."""
        batches = []
        start = 0
        for end in range(1, len(payloads) + 1):
            if end == len(payloads) or len(payloads[end]) != len(payloads[start]):
                length = len(payloads[start])
                rows = np.frombuffer(b"".join(payloads[start:end]), dtype=np.uint8)
                batches += self.decode_rows(stamps_ns[start:end], rows.reshape(end - start, length))
                start = end
        return batches

    def _drop(self, reason: str, n: int) -> None:
        if n:
            self.counters.drop(reason, n)

    def decode_rows(self, stamps_ns: list[int], payloads: np.ndarray) -> list[PacketBatch]:
        """Payloads of one length (uint8 rows), as batches of :func:`rows_per_batch` rows."""
        step = rows_per_batch(payloads.shape[1])
        batches = []
        for start in range(0, len(payloads), step):
            batch = self._decode_batch(
                stamps_ns[start : start + step], payloads[start : start + step]
            )
            if batch is not None:
                batches.append(batch)
        return batches

    def _decode_batch(self, stamps_ns: list[int], payloads: np.ndarray) -> PacketBatch | None:
        """Payloads of one length (uint8 rows): header checks and CSI decoding, vectorised."""
        n_packets, length = payloads.shape
        self.counters.count("packets", n_packets)
        if length < HEADER_BYTES:
            self._drop("truncated", n_packets)
            return None
        if (length - HEADER_BYTES) % 4:
            self._drop("bad_length", n_packets)
            return None
        if payloads.strides[1] != 1:
            payloads = np.ascontiguousarray(payloads)
        rows = payloads.view(_dtype((length - HEADER_BYTES) // 4))[:, 0]
        n_words = rows["words"].shape[1]
        chanspec = rows["chanspec"]
        bw = _BW_BY_CODE[(chanspec >> 11) & 7]
        channel = chanspec & 0xFF
        keep = self._valid_header(rows)
        usable = (bw != 0) & (channel != 0)
        # One run has one length, so one number of words: each chanspec must agree with it.
        matches = bw * 16 // 5 == n_words
        if not (usable & matches).all():
            self._drop("unknown_chanspec", int((keep & ~usable).sum()))
            self._drop("n_sub_mismatch", int((keep & usable & ~matches).sum()))
            keep &= usable & matches
        if not keep.all():
            index = np.flatnonzero(keep)
            if len(index) == 0:
                return None
            rows = rows[index]
            stamps_ns = [stamps_ns[i] for i in index.tolist()]
        plain = (rows["magic"] == RSSI_MAGIC) & (rows["rssi"] == 0x11) & (rows["fc"] == 0x11)
        conf = rows["csiconf"]
        macs = rows["mac"].tobytes()
        words = rows["words"]
        self.counters.count("packets_decoded", len(rows))
        return PacketBatch(
            stamp_ns=stamps_ns,
            txmac=[macs[i : i + 6] for i in range(0, len(macs), 6)],
            seq=(rows["seq"] >> 4).tolist(),
            core=((conf >> self.chip.core_shift) & 7).tolist(),
            stream=((conf >> self.chip.stream_shift) & 7).tolist(),
            chan=(rows["chanspec"] & 0xFF).tolist(),
            rssi=np.where(plain, RSSI_UNKNOWN, rows["rssi"]).tolist(),
            fc=np.where(plain, 0, rows["fc"]).tolist(),
            bw=n_words * 5 // 16,
            csi=self._float(words) if self._float is not None else unpack_int16(words),
        )

    def _valid_header(self, rows: np.ndarray) -> np.ndarray:
        """Rows with a Nexmon magic, this chip's id and a core/stream inside the 4x4 layout."""
        chip = rows["chip"]
        conf = rows["csiconf"]
        keep: np.ndarray = (rows["magic"] == RSSI_MAGIC) & (chip == self.chip.nexmon_id)
        keep &= (conf & self._out_of_range_bits) == 0
        if keep.all():
            return keep
        # Something is off: say what, once per reason.
        magic = rows["magic"] == RSSI_MAGIC
        self._drop("bad_magic", int((~magic).sum()))
        known = magic & np.isin(chip, list(_CHIP_BY_ID))
        self._drop("unknown_chip", int((magic & ~known).sum()))
        other = known & (chip != self.chip.nexmon_id)
        for chip_id in np.unique(chip[other]).tolist():
            self._drop(f"wrong_chip/{_CHIP_BY_ID[chip_id]}", int((chip[other] == chip_id).sum()))
        self._drop("core_or_stream_out_of_range", int((known & ~other & ~keep).sum()))
        return keep

    @property
    def _out_of_range_bits(self) -> int:
        """csiconf bits that would put the core or the stream above 3."""
        return (4 << self.chip.core_shift) | (4 << self.chip.stream_shift)
