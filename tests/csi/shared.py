"""Where the shared capture lives: ``../shared/data`` beside the clone (CI has it there too)."""

from pathlib import Path

SHARED_DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
SHARED_PCAP = SHARED_DATA / "nexmon_bcm4366c0_80mhz_example.pcap"
