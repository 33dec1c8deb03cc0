"""The CSI ingest chain in one object: UDP payloads in, filtered ``CsiFrame`` s out.

The node, ``wais ingest`` and the offline runner use this same object, so a capture turns into
the same frames however it is read. Thread-safe: a source thread feeds it while the node's
diagnostics timer reads the counters.
"""

import threading

from csi_node.assembly import FrameAssembler, FrameFilter
from csi_node.config import CsiConfig
from csi_node.nexmon import CHIPS, NexmonDecoder
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import CsiFrame, mac_from_str
from wais_ros.core.time import s_to_ns

SOURCES = ("udp", "pcap", "bag")


def frame_filter(config: CsiConfig) -> FrameFilter:
    """The MAC allow-list and channel filter of a config (ConfigError naming a bad entry)."""
    macs = set()
    for text in config.mac_allowlist:
        try:
            macs.add(mac_from_str(text))
        except ValueError:
            raise ConfigError(f"mac_allowlist: not a MAC address: {text!r}") from None
    for chan in config.channels:
        if not 1 <= chan <= 255:
            raise ConfigError(f"channels: {chan} is not a Wi-Fi channel number")
    return FrameFilter(frozenset(macs), frozenset(config.channels))


def check_config(config: CsiConfig) -> None:
    """Start-up errors for parameters no source can work with."""
    if config.source not in SOURCES:
        raise ConfigError(f"source: '{config.source}' is not one of {', '.join(SOURCES)}")
    if config.chip not in CHIPS:
        raise ConfigError(f"chip: '{config.chip}' is not one of {', '.join(CHIPS)}")
    if not config.frame_timeout > 0:
        raise ConfigError(f"frame_timeout: must be positive, got {config.frame_timeout}")
    if config.rate < 0:
        raise ConfigError(f"rate: must be >= 0 (0 = as fast as possible), got {config.rate}")
    if config.max_transmitters < 1:
        raise ConfigError(f"max_transmitters: must be >= 1, got {config.max_transmitters}")
    if not 0 < config.port < 65536:
        raise ConfigError(f"port: {config.port} is not a UDP port")
    if config.source in ("pcap", "bag") and not config.path:
        raise ConfigError(f"path: source '{config.source}' needs the file to replay")


class CsiIngest:
    """Decoder + frame assembler + filter, with one set of counters."""

    def __init__(self, config: CsiConfig, counters: Counters | None = None) -> None:
        check_config(config)
        self.counters = counters or Counters("csi_node")
        self.filter = frame_filter(config)
        self.decoder = NexmonDecoder(config.chip, self.counters)
        self.assembler = FrameAssembler(
            self.counters,
            s_to_ns(config.frame_timeout),
            rx_id=config.rx_id,
            frame_id=config.frame_id,
            frame_filter=self.filter,
            max_transmitters=config.max_transmitters,
        )
        self.lock = threading.Lock()

    def packets(self, stamps_ns: list[int], payloads: list[bytes]) -> list[CsiFrame]:
        """Decode and assemble UDP payloads received at ``stamps_ns``; the frames they close."""
        with self.lock:
            frames: list[CsiFrame] = []
            for batch in self.decoder.decode(stamps_ns, payloads):
                frames.extend(self.assembler.add(batch))
            return frames

    def expire(self, now_ns: int) -> list[CsiFrame]:
        """Frames whose wait for missing packets ended before ``now_ns``."""
        with self.lock:
            return self.assembler.expire(now_ns)

    def flush(self) -> list[CsiFrame]:
        """Every frame still waiting (end of a capture)."""
        with self.lock:
            return self.assembler.flush()

    def recorded(self, frame: CsiFrame) -> CsiFrame | None:
        """A frame from a recording, if the filter keeps it (counted either way)."""
        with self.lock:
            self.counters.count("frames_read")
            reason = self.filter.passes(frame.txmac, frame.chan)
            if reason is not None:
                self.counters.drop(reason)
                return None
            frame.ap_id = self.assembler.ap_id(frame.txmac)
            self.assembler.heard(frame.txmac)
            self.counters.count("frames")
            return frame

    def snapshot(self) -> dict[str, int]:
        with self.lock:
            return self.counters.snapshot()
