"""The UWB ingest chain in one object: CIRs and chip ranges in, ranges with their paths out.

Every source (a DecaRanging log, a DWM1001, a recording) and ``wais ingest`` feed this same
object, so a range gets the same sigma and reflections however it arrives. The rule: a range
takes its sigma and reflections from the latest CIR of its anchor-tag pair received since the
pair's previous range (the exchange's own CIR), else it passes as it came; its anchor position
comes from the ``anchors`` parameter when that names the anchor. Thread-safe: a source thread
feeds it while the node's diagnostics timer reads the counters.
"""

import dataclasses
import math
import threading

from uwb_node.cir import analyse_cir
from uwb_node.config import UwbConfig
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.uwb import UwbCirSample, UwbRangeMeasurement, parse_anchors

SOURCES = ("serial", "log", "bag")


def check_config(config: UwbConfig) -> None:
    """Start-up errors for parameters no source can work with."""
    if config.source not in SOURCES:
        raise ConfigError(f"source: '{config.source}' is not one of {', '.join(SOURCES)}")
    if config.source in ("log", "bag") and not config.path:
        raise ConfigError(f"path: source '{config.source}' needs the file to replay")
    if config.source == "serial" and not config.port:
        raise ConfigError("port: source 'serial' needs the DWM1001's serial device")
    if config.rate < 0:
        raise ConfigError(f"rate: must be >= 0 (0 = as fast as possible), got {config.rate}")
    if len(config.tag_pose) != 6:
        raise ConfigError(
            f"tag_pose: needs 6 values (x, y, z, roll, pitch, yaw), got {config.tag_pose}"
        )
    if not config.threshold_sigma > 0 or config.search_back < 0 or config.max_reflections < 0:
        raise ConfigError("threshold_sigma must be > 0, search_back and max_reflections >= 0")


class UwbIngest:
    """CIR analysis, tag filter and anchor positions, with one set of counters.

    Counters: ``cir``, ``range`` (passed on); drops ``other_tag`` (not ``tag_id``), ``no_cir_path``
    (a CIR with no path above the noise: its range passes without sigma and reflections),
    ``bad_range`` (not finite or negative).
    """

    def __init__(self, config: UwbConfig, counters: Counters | None = None) -> None:
        check_config(config)
        self.config = config
        self.counters = counters or Counters("uwb_node")
        self.anchors = parse_anchors(config.anchors)
        self._pending: dict[tuple[str, str], UwbCirSample] = {}
        self._lock = threading.Lock()

    def _wanted(self, tag_id: str) -> bool:
        if self.config.tag_id and tag_id != self.config.tag_id:
            self.counters.drop("other_tag")
            return False
        return True

    def cir(self, sample: UwbCirSample) -> UwbCirSample | None:
        """The CIR to publish (None: filtered out); kept for its pair's next range."""
        with self._lock:
            if not self._wanted(sample.tag_id):
                return None
            self.counters.count("cir")
            self._pending[(sample.anchor_id, sample.tag_id)] = sample
            return sample

    def range(self, measured: UwbRangeMeasurement) -> UwbRangeMeasurement | None:
        """The range to publish, with its CIR's sigma and reflections (None: dropped)."""
        with self._lock:
            if not self._wanted(measured.tag_id):
                return None
            if not (math.isfinite(measured.range_m) and measured.range_m >= 0.0):
                self.counters.drop("bad_range")
                return None
            result = measured
            position = self.anchors.get(measured.anchor_id)
            if position is not None:
                result = dataclasses.replace(result, anchor_position=position.copy())
            sample = self._pending.pop((measured.anchor_id, measured.tag_id), None)
            if sample is not None:
                paths = analyse_cir(sample.cir, sample.sample_period_s, self.config)
                if paths is None:
                    self.counters.drop("no_cir_path")
                else:
                    result = dataclasses.replace(
                        result,
                        range_sigma_m=paths.range_sigma_m,
                        reflection_excess_m=paths.reflection_excess_m,
                        reflection_power_db=paths.reflection_power_db,
                    )
            self.counters.count("range")
            return result

    def count(self, name: str, n: int = 1) -> None:
        """Count ``name`` (a source's own events) under the lock."""
        with self._lock:
            self.counters.count(name, n)

    def drop(self, reason: str, n: int = 1) -> None:
        """Count a source's rejected input under the lock."""
        with self._lock:
            self.counters.drop(reason, n)

    def snapshot(self) -> dict[str, int]:
        """The counters, read under the lock."""
        with self._lock:
            return self.counters.snapshot()
