"""From raw frames to clean CSI on the used subcarriers, or a reason to drop them.

Per frame: check the sizes against the bandwidth and the array, keep the used subcarriers,
refuse NaN/inf on them (the unused bins are never read), undo the chip quirks, multiply in the
phase compensation of this radio and channel (or mark the frame uncalibrated, warned once), and
refuse frames with a dead receive antenna or no power at all. Transmit streams that carry
nothing (WiROS radios send zeros for them) stay: they add nothing to any of the algorithms'
sums. The numeric work is done for a batch of frames of one radio, channel and shape at once
(numpy per call costs microseconds; per packet that is the whole budget).
"""

import logging
from dataclasses import dataclass

import numpy as np

from processing_node.band import Band, band_of
from processing_node.compensation import compensation_path
from processing_node.quirks import quirk_bins, quirk_factors
from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import CsiFrame
from wais_ros.core.subcarriers import supported_bandwidths

logger = logging.getLogger(__name__)


def check_rx_chains(rx_chains: list[int], n_rx: int) -> tuple[int, ...]:
    """``rx_chains`` as a tuple if it names ``n_rx`` distinct CSI rows (or none), else a
    ConfigError: a radio whose cores have a gap (0, 1, 3) or whose cores are not in the order
    of the antennas along the array says so here."""
    if not rx_chains:
        return ()
    if len(rx_chains) != n_rx or len(set(rx_chains)) != n_rx or min(rx_chains) < 0:
        raise ConfigError(
            f"parameter 'rx_chains' must list {n_rx} distinct CSI rows (one per antenna of "
            f"rx_position), got {list(rx_chains)}"
        )
    return tuple(rx_chains)


@dataclass
class Route:
    """How every frame of one (rx_id, chan, bw) is turned into clean CSI."""

    band: Band
    #: raw bins read for the used subcarriers (a chip's garbled subcarrier read from a neighbour)
    bins: np.ndarray
    #: quirk factors times compensation phasors ``(n_used, n_rx, 1)``; None = nothing to apply
    multiplier: np.ndarray | None
    calibrated: bool
    #: why every frame of this route is dropped (a compensation file of another bandwidth)
    refusal: str | None = None


@dataclass
class PreparedBatch:
    """Clean CSI of a batch of frames of one route, and per frame the reason to drop it."""

    #: complex ``(F, n_used, n_rx, n_tx)``
    csi: np.ndarray
    #: per frame: None (usable) or the drop reason
    refusals: list[str | None]
    #: per frame: how many transmit streams carry power
    n_streams: np.ndarray


class FramePreparer:
    """Checks frames and makes their clean CSI; warns once about each kind of problem."""

    def __init__(
        self,
        n_rx: int,
        chip_quirks: str,
        compensation: dict[tuple[str, int], np.ndarray],
        compensation_dir: str,
        dead_antenna_db: float,
        warn_uncalibrated: bool = True,
        rx_chains: tuple[int, ...] = (),
    ) -> None:
        self.n_rx = n_rx
        #: CSI rows that are the antennas, in antenna order (empty: rows 0 .. n_rx - 1)
        self.rx_chains = list(rx_chains)
        self.chip_quirks = chip_quirks
        self.compensation = compensation
        self.compensation_dir = compensation_dir
        self.dead_ratio = 10.0 ** (dead_antenna_db / 10.0)
        self.warn_uncalibrated = warn_uncalibrated
        self._routes: dict[tuple[str, int, int], Route] = {}
        self._warned: set[object] = set()

    def warn_once(self, key: object, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            logger.warning(message)

    def check(self, frame: CsiFrame) -> str | None:
        """Why the frame's sizes make it unusable, or None (no numeric work)."""
        if frame.bw not in supported_bandwidths():
            self.warn_once(
                ("bw", frame.bw), f"frames of {frame.bw} MHz are dropped (supported: 20, 40, 80)"
            )
            return "unsupported_bandwidth"
        csi = frame.csi
        if csi.ndim != 3 or csi.shape[0] != band_of(frame.chan, frame.bw).n_raw:
            return "n_sub_mismatch"
        if self.rx_chains:
            if csi.shape[1] <= max(self.rx_chains):
                self.warn_once(
                    ("rows", csi.shape[1]),
                    f"frames with {csi.shape[1]} receive chains are dropped: rx_chains reads "
                    f"row {max(self.rx_chains)}",
                )
                return "antenna_count_mismatch"
        elif csi.shape[1] != self.n_rx:
            self.warn_once(
                ("rows", csi.shape[1]),
                f"frames with {csi.shape[1]} receive chains are dropped: rx_position lists "
                f"{self.n_rx} antennas",
            )
            return "antenna_count_mismatch"
        return None

    def route(self, frame: CsiFrame) -> Route:
        """The route of a frame that passed :meth:`check`."""
        key = (frame.rx_id, frame.chan, frame.bw)
        route = self._routes.get(key)
        if route is None:
            route = self._make_route(frame, band_of(frame.chan, frame.bw))
            self._routes[key] = route
        return route

    def _make_route(self, frame: CsiFrame, band: Band) -> Route:
        quirks = quirk_factors(self.chip_quirks, band)[:, None, None]
        bins = quirk_bins(self.chip_quirks, band)
        phasors = self.compensation.get((frame.rx_id, frame.chan))
        where = f"radio '{frame.rx_id}' channel {frame.chan}"
        if phasors is None:
            source = (
                f"no file {compensation_path(self.compensation_dir, frame.rx_id, frame.chan)}"
                if self.compensation_dir
                else "compensation_dir is empty"
            )
            if self.warn_uncalibrated:
                logger.warning(f"{source}: bearings of {where} are UNCALIBRATED (calibrated=false)")
            return Route(band, bins, None if np.all(quirks == 1.0) else quirks, calibrated=False)
        if phasors.shape[0] != band.bins.size:
            logger.warning(
                f"compensation for {where} has {phasors.shape[0]} subcarriers but its "
                f"{band.bw} MHz frames use {band.bins.size}: those frames are dropped"
            )
            return Route(band, bins, None, False, refusal="compensation_bandwidth_mismatch")
        return Route(band, bins, quirks * phasors, calibrated=True)

    def prepare(self, route: Route, raw: np.ndarray) -> PreparedBatch:
        """Clean CSI of frames of one route stacked as ``(F, n_raw, n_rx, n_tx)``."""
        x = np.take(raw, route.bins, axis=1)
        if self.rx_chains:
            x = np.ascontiguousarray(x[:, :, self.rx_chains, :])
        if route.multiplier is not None:
            x = x * route.multiplier
        parts = x.view(np.float64)  # x is contiguous: (F, n_used, n_rx, 2 n_tx) real parts
        power = (parts * parts).sum(axis=1).reshape(x.shape[0], x.shape[2], -1, 2).sum(axis=3)
        # NaN or inf on a used subcarrier makes its power non-finite (unused bins are ignored)
        finite = np.isfinite(power).all(axis=(1, 2))
        if not finite.all():
            x = np.where(finite[:, None, None, None], x, 0.0)
            power = np.where(finite[:, None, None], power, 0.0)
        per_antenna = power.sum(axis=2)
        n_streams = np.count_nonzero(power.sum(axis=1) > 0.0, axis=1)
        dead = per_antenna.min(axis=1) <= self.dead_ratio * per_antenna.max(axis=1)
        usable = finite & (n_streams > 0) & ~dead
        if route.refusal is None and usable.all():
            return PreparedBatch(x, [None] * raw.shape[0], n_streams)
        refusals: list[str | None] = []
        for i in range(raw.shape[0]):
            if route.refusal is not None:
                refusals.append(route.refusal)
            elif not finite[i]:
                refusals.append("nonfinite_csi")
            elif n_streams[i] == 0:
                refusals.append("no_power")
            elif dead[i]:
                refusals.append("dead_antenna")
                self.warn_once(
                    ("dead", int(per_antenna[i].argmin())),
                    f"antenna {int(per_antenna[i].argmin())} has no power in some frames: "
                    "those frames are dropped",
                )
            else:
                refusals.append(None)
        return PreparedBatch(x, refusals, n_streams)
