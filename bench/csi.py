"""CSI ingest speed: Nexmon decoding and frame assembly against csiread on the same capture.

Figures (best of several interleaved repeats, so load from other processes hits both sides):
- decode: the shared pcap read and decoded to per-packet CSI, ours / csiread's ``read()``;
- decode + assembly, packets/s: the shared pcap (one core, one packet per frame) and a
  synthetic 4-core capture of the same size (four packets per 4x4 frame), to 4x4 CsiFrames.
"""

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.pcap import CapturedPacket, PcapReader, write_pcap
from csi_node.sources import DECODE_ROWS, capture_frames

SHARED_PCAP = (
    Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
) / "nexmon_bcm4366c0_80mhz_example.pcap"
TARGET_PACKETS_PER_S = 50_000
REPEATS = 15


def _best(fn: Callable[[], object], repeats: int = REPEATS) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _four_core_capture(source: Path, out: Path) -> int:
    """The shared capture's payloads re-sent as cores 0-3 of each frame (csiconf high byte)."""
    packets = []
    for stamp, payload in PcapReader(source, 5500, CsiIngest(CsiConfig()).counters):
        for core in range(4):
            header = bytearray(payload[:18])
            header[13] = core
            packets.append(CapturedPacket(stamp + core * 1000, bytes(header) + payload[18:]))
    write_pcap(out, packets)
    return len(packets)


def main() -> int:
    import csiread

    config = CsiConfig(source="pcap", path=str(SHARED_PCAP))
    n_packets = sum(1 for _ in PcapReader(SHARED_PCAP, 5500, CsiIngest(config).counters))

    def ours_decode() -> None:
        ingest = CsiIngest(config)
        for stamps, rows in PcapReader(SHARED_PCAP, 5500, ingest.counters).batches(DECODE_ROWS):
            ingest.decoder.decode_rows(stamps, rows)

    def theirs_decode() -> None:
        csiread.Nexmon(str(SHARED_PCAP), chip="4366c0", bw=80, if_report=False).read()

    def assemble(path: Path) -> Callable[[], None]:
        def run() -> None:
            ingest = CsiIngest(config)
            for _ in capture_frames(PcapReader(path, 5500, ingest.counters), ingest):
                pass

        return run

    ours, theirs = float("inf"), float("inf")
    for _ in range(3):  # interleave the two sides against drifting load
        ours = min(ours, _best(ours_decode, REPEATS // 3))
        theirs = min(theirs, _best(theirs_decode, REPEATS // 3))
    one_core = _best(assemble(SHARED_PCAP))
    with tempfile.TemporaryDirectory() as tmp:
        four_path = Path(tmp) / "four_cores.pcap"
        n_four = _four_core_capture(SHARED_PCAP, four_path)
        four_core = _best(assemble(four_path))

    rows = [
        ("decode, shared pcap: csiread time / ours", theirs / ours, ">= 1.0"),
        ("decode+assembly, 1 core/frame: packets/s", n_packets / one_core, f">= {50_000}"),
        ("decode+assembly, 4 cores/frame: packets/s", n_four / four_core, f">= {50_000}"),
    ]
    print(f"{'figure':<46} {'measured':>12}  target")
    for name, value, target in rows:
        print(f"{name:<46} {value:>12.2f}  {target}")
    print(
        f"(ours {ours * 1e3:.2f} ms, csiread {theirs * 1e3:.2f} ms for {n_packets} packets; "
        f"assembly {one_core * 1e3:.2f} ms / {n_packets}, {four_core * 1e3:.2f} ms / {n_four})"
    )
    met = (
        theirs / ours >= 1.0
        and n_packets / one_core >= TARGET_PACKETS_PER_S
        and n_four / four_core >= TARGET_PACKETS_PER_S
    )
    return 0 if met else 1


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
