"""The UWB ingest chain in one object: CIRs and chip ranges in, ranges with their paths out.

Every source (a DecaRanging log, a DWM1001, a recording) and ``wais ingest`` feed this same
object, so a range gets the same sigma and reflections however it arrives. The rule: a range
takes its sigma and reflections from the latest CIR of its anchor-tag pair received since the
pair's previous range (the exchange's own CIR), else it passes as it came; its anchor position
comes from the ``anchors`` parameter when that names the anchor. Values no radio can report (a
range beyond ``MAX_RANGE_M``, a NaN sigma, an anchor 10^300 m away, a CIR without a sample
period) are dropped and counted here, so the back end never meets them. Thread-safe: a source
thread feeds it while the node's diagnostics timer reads the counters.
"""

import dataclasses
import math
import threading

import numpy as np

from uwb_node.cir import analyse_cir
from uwb_node.config import UwbConfig
from uwb_node.tracker import MODES
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.recent import RecentKeys
from wais_ros.core.uwb import MAX_COORDINATE_M, UwbCirSample, UwbRangeMeasurement, parse_anchors

SOURCES = ("serial", "log", "bag")
#: metres: far beyond any UWB two-way range (a DW1000 link reaches a few hundred metres)
MAX_RANGE_M = 1000.0
#: anchor-tag pairs whose latest CIR is kept for their next range (random IDs come without end)
MAX_PAIRS = 4096


#: parameters that only make sense > 0 (a period, a sigma, a step, a size, ...) and >= 0
_POSITIVE = (
    "threshold_sigma",
    "max_excess_m",
    "bandwidth_hz",
    "baudrate",
    "fix_window_s",
    "fix_huber_sigma",
    "fix_outlier_sigma",
    "fix_range_sigma_m",
    "fix_bias_prior_sigma_m",
    "track_accel_sigma",
    "track_gate_sigma",
    "track_timeout_s",
    "track_initial_speed_sigma",
    "walls_angle_step_deg",
    "walls_offset_step_m",
    "walls_max_offset_m",
    "walls_gate_m",
    "walls_min_support",
    "walls_max_tag_sigma_m",
    "walls_buffer",
    "walls_update_period_s",
)
_NON_NEGATIVE = (
    "summary_period",
    "search_back",
    "max_reflections",
    "side_lobe_taps",
    "sigma_floor_m",
    "fix_planar_tolerance_m",
    "track_link_sigma_m",
    "track_link_walk",
    "track_smooth_lag_s",
)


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
    if len(config.tag_pose) != 6 or not all(math.isfinite(v) for v in config.tag_pose):
        raise ConfigError(
            f"tag_pose: needs 6 finite values (x, y, z, roll, pitch, yaw), got {config.tag_pose}"
        )
    if config.track_mode not in MODES:
        raise ConfigError(f"track_mode: '{config.track_mode}' is not one of {', '.join(MODES)}")
    for name in _POSITIVE:
        if not getattr(config, name) > 0:  # NaN too
            raise ConfigError(f"{name}: must be > 0, got {getattr(config, name)}")
    for name in _NON_NEGATIVE:
        if not getattr(config, name) >= 0:
            raise ConfigError(f"{name}: must be >= 0, got {getattr(config, name)}")
    if not 0 <= config.walls_min_fraction <= 1:
        raise ConfigError(f"walls_min_fraction: must be in [0, 1], got {config.walls_min_fraction}")


class UwbIngest:
    """CIR analysis, tag filter and anchor positions, with one set of counters.

    Counters: ``cir``, ``range`` (passed on), ``cir_pairs_forgotten`` (a pair's unused CIR
    forgotten beyond ``MAX_PAIRS``); drops ``other_tag`` (not ``tag_id``), ``no_cir_path`` (a
    CIR with no path above the noise: its range passes without sigma and reflections),
    ``bad_range`` (not finite, negative or beyond ``MAX_RANGE_M``), ``bad_range_sigma`` (not
    finite or negative), ``bad_anchor_position`` (partly unknown, or beyond
    ``MAX_COORDINATE_M``), ``bad_reflection`` (a reflection not finite or not longer than the
    direct path: removed, the range passes), ``bad_cir`` (not one finite sample period > 0 and
    one row of taps).
    """

    def __init__(self, config: UwbConfig, counters: Counters | None = None) -> None:
        check_config(config)
        self.config = config
        self.counters = counters or Counters("uwb_node")
        self.anchors = parse_anchors(config.anchors)
        self._pending: dict[tuple[str, str], UwbCirSample] = {}
        self._recent: RecentKeys[tuple[str, str]] = RecentKeys(MAX_PAIRS)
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
            period = sample.sample_period_s
            if not (math.isfinite(period) and period > 0.0 and np.ndim(sample.cir) == 1):
                self.counters.drop("bad_cir")
                return None
            self.counters.count("cir")
            key = (sample.anchor_id, sample.tag_id)
            self._pending[key] = sample
            forget = self._recent.touch(key)
            if forget is not None and self._pending.pop(forget, None) is not None:
                self.counters.count("cir_pairs_forgotten")
            return sample

    def _bad(self, measured: UwbRangeMeasurement) -> str | None:
        """Why a range is no measurement (None: it is one)."""
        if not (math.isfinite(measured.range_m) and 0.0 <= measured.range_m <= MAX_RANGE_M):
            return "bad_range"
        if not (math.isfinite(measured.range_sigma_m) and measured.range_sigma_m >= 0.0):
            return "bad_range_sigma"
        position = np.asarray(measured.anchor_position, dtype=np.float64)
        unknown = np.isnan(position)
        if position.shape != (3,) or (
            not unknown.all() and not (np.abs(position) <= MAX_COORDINATE_M).all()
        ):
            return "bad_anchor_position"
        return None

    def _sound_reflections(self, measured: UwbRangeMeasurement) -> UwbRangeMeasurement:
        """The range without the reflections that are no path (NaN, not beyond the direct)."""
        excess = np.asarray(measured.reflection_excess_m, dtype=np.float64)
        power = np.asarray(measured.reflection_power_db, dtype=np.float64)
        if excess.shape != power.shape or excess.ndim != 1:
            self.counters.drop("bad_reflection", max(excess.size, power.size))
            return dataclasses.replace(
                measured, reflection_excess_m=np.zeros(0), reflection_power_db=np.zeros(0)
            )
        sound = np.isfinite(excess) & (excess > 0.0) & np.isfinite(power)
        if sound.all():
            return measured
        self.counters.drop("bad_reflection", int(sound.size - np.count_nonzero(sound)))
        return dataclasses.replace(
            measured, reflection_excess_m=excess[sound], reflection_power_db=power[sound]
        )

    def range(self, measured: UwbRangeMeasurement) -> UwbRangeMeasurement | None:
        """The range to publish, with its CIR's sigma and reflections (None: dropped)."""
        with self._lock:
            if not self._wanted(measured.tag_id):
                return None
            bad = self._bad(measured)
            if bad is not None:
                self.counters.drop(bad)
                return None
            result = self._sound_reflections(measured)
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
