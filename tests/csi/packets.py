"""Nexmon UDP payloads built from their documented layout (docs/FACTS.md s.4), for the csi tests."""

import struct

import numpy as np

MAC = bytes.fromhex("1883bf65709f")
CHANSPEC_80 = 0xE06A  # channel 106, bandwidth code 4 (80 MHz), 5 GHz band
CHANSPEC = {80: 0xE06A, 40: 0xD866, 20: 0xD064}  # channels 106, 102, 100
CHIP_ID = {"bcm4366c0": 106, "bcm4358": 3, "bcm43455c0": 101, "bcm4339": 1}


def csiconf(chip: str, core: int, stream: int) -> int:
    """The core/stream field: high byte on bcm4366c0, low byte on the other chips."""
    if chip == "bcm4366c0":
        return (core << 8) | (stream << 11)
    return core | (stream << 3)


def payload(
    words: np.ndarray,
    *,
    chip: str = "bcm4366c0",
    mac: bytes = MAC,
    seq: int = 100,
    core: int = 0,
    stream: int = 0,
    chanspec: int = CHANSPEC_80,
    rssi: int | None = None,
    fc: int = 0x80,
) -> bytes:
    """One UDP payload: plain header (no RSSI) or the RSSI build's header when ``rssi`` is set."""
    plain = rssi is None
    head = struct.pack("<I", 0x11111111) if plain else struct.pack("<HbB", 0x1111, rssi, fc)
    head += mac + struct.pack(
        "<HHHH", (seq << 4) & 0xFFFF, csiconf(chip, core, stream), chanspec, CHIP_ID[chip]
    )
    return head + np.asarray(words, dtype="<u4").tobytes()


def float_words(
    real: np.ndarray, imag: np.ndarray, exponent: np.ndarray, mantissa_bits: int, exponent_bits: int
) -> np.ndarray:
    """Packed-float words from signed integer fields and two's-complement exponents."""
    real, imag, exponent = (np.asarray(a, dtype=np.int64) for a in (real, imag, exponent))
    sign_shift = mantissa_bits - 1

    def field(v: np.ndarray) -> np.ndarray:
        return (np.abs(v) | ((v < 0).astype(np.int64) << sign_shift)).astype(np.uint64)

    e = (exponent & ((1 << exponent_bits) - 1)).astype(np.uint64)
    word = (
        (field(real) << np.uint64(exponent_bits + mantissa_bits))
        | (field(imag) << np.uint64(exponent_bits))
        | e
    )
    return word.astype(np.uint32)
