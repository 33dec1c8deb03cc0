"""The bearing estimator: per-AP windows of clean CSI in, direct-path bearings out.

One object serves the node and the offline runner: ``add(frame)`` returns the bearings that
frame made ready, decided from the frame stamps alone, so online and offline agree.
"""

import logging
from typing import Any

import numpy as np

from processing_node.band import Band, aliased_bearings, band_of, n_used_to_bandwidth
from processing_node.compensation import load_compensation_dir
from processing_node.config import ProcessingConfig
from processing_node.fft2d import Fft2d
from processing_node.music import Music
from processing_node.pcab import Pcab
from processing_node.preprocessing import FramePreparer, Route, check_rx_chains
from processing_node.quirks import check_chip_quirks
from processing_node.search import search_for_array
from processing_node.spotfi import SpotFi
from processing_node.ula_tof import UlaTof
from processing_node.window import ApWindow, Packet
from wais_ros.core.array_geometry import antenna_positions
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import BearingMeasurement, CsiFrame, elevation_tangent
from wais_ros.core.recent import RecentKeys
from wais_ros.core.time import jump_back_ns, s_to_ns

logger = logging.getLogger(__name__)

ALGORITHMS = {cls.name: cls for cls in (Pcab, Fft2d, Music, SpotFi, UlaTof)}
#: frames prepared together at most (large batches fall out of the CPU caches)
CHUNK = 64
#: multipath moves the azimuth more than the elevation: on simulated `office` (seed 2, windows
#: of confidence >= 0.8) elevation errors are 0.3x what the azimuth's std predicts, so scaled
#: they are as conservative as the azimuth's (median |error| / sigma ~0.3 for both)
ELEVATION_SIGMA_RATIO = 0.3
#: a prepared frame: its packet feature (the algorithm's), its route and its transmit streams
Prepared = tuple[Any, Route, int]
#: a window due for a bearing: the bearing to fill in, its packets' features, their band
Ready = tuple[BearingMeasurement, list[Any], Band]


def _positions(config: ProcessingConfig) -> np.ndarray:
    try:
        return antenna_positions(config.rx_position)
    except ValueError as exc:
        raise ConfigError(f"parameter 'rx_position': {exc}") from None


def _check_numbers(config: ProcessingConfig) -> None:
    if not (config.window_s > 0.0 and config.hop_s > 0.0):
        raise ConfigError("window_s and hop_s must be positive seconds")
    if not (1 <= config.min_packets <= config.max_packets):
        raise ConfigError("need 1 <= min_packets <= max_packets")
    if config.max_transmitters < 1:
        raise ConfigError("parameter 'max_transmitters' must be >= 1")
    if not (0.0 < config.sigma_min_deg <= config.sigma_max_deg):
        raise ConfigError("need 0 < sigma_min_deg <= sigma_max_deg")
    if not 0.0 <= config.min_confidence <= 1.0:
        raise ConfigError("min_confidence must lie in [0, 1]")
    if not config.dead_antenna_db < 0.0:
        raise ConfigError("dead_antenna_db must be negative (dB below the strongest antenna)")


def elevation_sigma(aoa_sigma: float, elevation: float) -> float:
    """Std of an elevation from its azimuth's, ``sigma_aoa / tan(elevation)`` (see
    processing_node.pcab) times :data:`ELEVATION_SIGMA_RATIO`; NaN without an elevation."""
    if not np.isfinite(elevation):
        return float("nan")
    return ELEVATION_SIGMA_RATIO * aoa_sigma / elevation_tangent(elevation)


class BearingEstimator:
    """CSI frames in, :class:`BearingMeasurement` out (see the module docstring)."""

    def __init__(self, config: ProcessingConfig) -> None:
        self.config = config
        self.positions = _positions(config)
        if config.algo not in ALGORITHMS:
            raise ConfigError(
                f"parameter 'algo' must be one of {', '.join(ALGORITHMS)}, got {config.algo!r}"
            )
        check_chip_quirks(config.chip_quirks)
        _check_numbers(config)
        self.search = search_for_array(
            self.positions,
            config.search_min_deg,
            config.search_max_deg,
            config.coarse_step_deg,
            config.fine_step_deg,
        )
        self.algorithm = ALGORITHMS[config.algo](self.positions, self.search)
        self.counters = Counters("processing_node")
        compensation = load_compensation_dir(config.compensation_dir, self.positions.shape[0])
        for (rx_id, chan), phasors in compensation.items():
            self._check_band(band_of(chan, n_used_to_bandwidth(phasors.shape[0])), rx_id)
        self.preparer = FramePreparer(
            self.positions.shape[0],
            config.chip_quirks,
            compensation,
            config.compensation_dir,
            config.dead_antenna_db,
            rx_chains=check_rx_chains(config.rx_chains, self.positions.shape[0]),
        )
        self._windows: dict[bytes, ApWindow] = {}
        self._recent: RecentKeys[bytes] = RecentKeys(config.max_transmitters)
        self._jump_said = False
        self._band_usable: dict[tuple[int, int], bool] = {}
        self._shape_refusals: dict[tuple[int, int, tuple[int, ...]], str | None] = {}
        self._sigma = (
            float(np.radians(config.sigma_min_deg)),
            float(np.radians(config.sigma_max_deg)),
        )

    def _check_band(self, band: Band, rx_id: str) -> None:
        """ConfigError when a compensated channel is one the array cannot resolve."""
        pair = aliased_bearings(self.positions, band.centre_hz, self.search.coarse)
        if pair is not None:
            raise ConfigError(
                f"compensation for radio '{rx_id}' is for channel {band.chan}, where rx_position "
                f"aliases bearings {np.degrees(pair[0]):.0f} and {np.degrees(pair[1]):.0f} deg"
            )

    def _usable(self, band: Band) -> bool:
        key = (band.chan, band.bw)
        usable = self._band_usable.get(key)
        if usable is None:
            pair = aliased_bearings(self.positions, band.centre_hz, self.search.coarse)
            usable = pair is None
            if pair is not None:
                logger.warning(
                    f"channel {band.chan} ({band.bw} MHz): rx_position cannot tell bearing "
                    f"{np.degrees(pair[0]):.0f} from {np.degrees(pair[1]):.0f} deg (antennas too "
                    "far apart for this wavelength); its frames are dropped"
                )
            self._band_usable[key] = usable
        return usable

    def _window(self, txmac: bytes) -> ApWindow:
        forget = self._recent.touch(txmac)
        if forget is not None:  # bounded memory whatever MACs the air brings
            del self._windows[forget]
            self.counters.count("transmitters_forgotten")
        window = self._windows.get(txmac)
        if window is None:
            c = self.config
            window = ApWindow(s_to_ns(c.window_s), s_to_ns(c.hop_s), c.min_packets, c.max_packets)
            self._windows[txmac] = window
        return window

    def sigma_of(self, confidence: float) -> float:
        """Suggested std (radians) of a bearing: linear from sigma_min at confidence 1 to
        sigma_max when no path dominates (every eigenvalue equal, confidence 1 / n_rx)."""
        n_rx: int = self.positions.shape[0]
        spread: float = min(max((1.0 - confidence) / (1.0 - 1.0 / n_rx), 0.0), 1.0)
        return self._sigma[0] + (self._sigma[1] - self._sigma[0]) * spread

    def add(self, frame: CsiFrame) -> list[BearingMeasurement]:
        """Take one frame; return the bearings (0 or 1) it made ready."""
        return self.add_batch([frame])

    def add_batch(self, frames: list[CsiFrame]) -> list[BearingMeasurement]:
        """Take frames in stamp order; the same bearings as :meth:`add` one by one, for less
        CPU (the numeric work of frames of one radio, channel and shape is done at once)."""
        refusals = [self._static_refusal(f) for f in frames]
        prepared: list[Prepared | None] = [None] * len(frames)
        groups: dict[tuple[str, int, int, tuple[int, ...]], list[int]] = {}
        for i, frame in enumerate(frames):
            if refusals[i] is None:
                key = (frame.rx_id, frame.chan, frame.bw, frame.csi.shape)
                groups.setdefault(key, []).append(i)
        for members in groups.values():
            for k in range(0, len(members), CHUNK):
                self._prepare_chunk(frames, members[k : k + CHUNK], refusals, prepared)
        ready: list[Ready] = []
        for frame, refusal, item in zip(frames, refusals, prepared, strict=True):
            emitted = self._accept(frame, refusal, item)
            if emitted is not None:
                ready.append(emitted)
        self._solve(ready)
        threshold = self.config.min_confidence
        out = [bearing for bearing, _, _ in ready if bearing.confidence >= threshold]
        self.counters.count("bearings", len(out))
        if len(out) < len(ready):
            self.counters.count("windows_below_min_confidence", len(ready) - len(out))
        return out

    def _prepare_chunk(
        self,
        frames: list[CsiFrame],
        members: list[int],
        refusals: list[str | None],
        prepared: list[Prepared | None],
    ) -> None:
        """Clean CSI and per-packet features of frames of one route, in place by index."""
        route = self.preparer.route(frames[members[0]])
        batch = self.preparer.prepare(route, np.stack([frames[i].csi for i in members]))
        features = self.algorithm.features(batch.csi, route.band)
        n_streams = batch.n_streams.tolist()
        for j, i in enumerate(members):
            refusals[i] = batch.refusals[j]
            prepared[i] = (features[j], route, n_streams[j])

    def _solve(self, ready: list[Ready]) -> None:
        """Fill in aoa, confidence and sigma of the bearings a batch made ready, one call to
        the algorithm per band."""
        by_band: dict[Band, list[int]] = {}
        for i, (_, _, band) in enumerate(ready):
            by_band.setdefault(band, []).append(i)
        for band, members in by_band.items():
            results = self.algorithm.bearings([ready[i][1] for i in members], band)
            for i, arrival in zip(members, results, strict=True):
                bearing = ready[i][0]
                bearing.aoa = arrival.aoa
                bearing.confidence = arrival.confidence
                bearing.sigma = self.sigma_of(arrival.confidence)
                bearing.elevation = arrival.elevation
                bearing.elevation_sigma = elevation_sigma(bearing.sigma, arrival.elevation)

    def _static_refusal(self, frame: CsiFrame) -> str | None:
        """Why a frame is unusable before any numeric work (RSSI, sizes, channel), or None."""
        if frame.rssi < self.config.rssi_threshold:
            return "below_rssi_threshold"
        key = (frame.chan, frame.bw, frame.csi.shape)
        try:
            return self._shape_refusals[key]
        except KeyError:
            refusal = self.preparer.check(frame)
            if refusal is None and not self._usable(band_of(frame.chan, frame.bw)):
                refusal = "array_aliases_on_channel"
            self._shape_refusals[key] = refusal
            return refusal

    def _accept(
        self, frame: CsiFrame, refusal: str | None, prepared: Prepared | None
    ) -> Ready | None:
        """The per-AP, stamp-ordered part of :meth:`add`: checks, window, and when the window
        is due, a bearing to solve (with its window's features and band)."""
        self.counters.count("frames")
        window = self._windows.get(frame.txmac)
        last = None if window is None else window.last_stamp_ns
        if back_ns := jump_back_ns(frame.stamp_ns, last):
            # a jump back in time (a replay looping, a clock reset): this AP starts afresh
            assert window is not None
            del self._windows[frame.txmac]
            self.counters.count("windows_restarted_on_time_jump")
            if not self._jump_said:
                self._jump_said = True
                logger.warning(
                    f"CSI stamps jumped back {back_ns / 1e9:.1f} s (a replay "
                    "looping, a clock reset?): the APs' windows start again (said once; "
                    "counted as windows_restarted_on_time_jump)"
                )
        elif last is not None and frame.stamp_ns < last:
            self.counters.drop("stamp_backwards")
            return None
        if refusal == "below_rssi_threshold":
            self.counters.count(refusal)
            return None
        if refusal is not None:
            self.counters.drop(refusal)
            return None
        assert prepared is not None, "a frame without a refusal was prepared"
        packet_feature, route, n_tx = prepared
        window = self._window(frame.txmac)
        key = (frame.rx_id, frame.chan, frame.bw)
        if window.key != key:
            window.reset(key)
        self.counters.count("frames_used")
        if not window.add(Packet(frame.stamp_ns, frame.rssi, packet_feature)):
            return None
        window.emitted()
        self.counters.count("windows")
        rssi = window.rssi()
        bearing = BearingMeasurement(
            stamp_ns=window.stamp_ns(),
            txmac=frame.txmac,
            aoa=float("nan"),
            rssi=[round(sum(rssi) / len(rssi))],
            ap_id=frame.ap_id,
            seq=window.n_bearings - 1,
            n_rx=self.positions.shape[0],
            n_tx=n_tx,
            frame_id=frame.frame_id,
            n_packets=len(rssi),
            calibrated=route.calibrated,
        )
        return bearing, window.features(), route.band
