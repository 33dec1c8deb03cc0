"""The UWB side of a simulated run: who ranges when, and what the chips report.

The anchors take turns (TDMA), each ranging with the tag once per beacon period at the tag's
true position at that instant. Each exchange is a double-sided TWR: three frames (poll,
response, final), each received through the same paths with its own noise and sub-tap phase and
timestamped at its leading edge; the anchor's and the tag's crystals are off by a few ppm and
wander. The recording gets what the chips report: the poll's CIR accumulator with the chip's
first-path index on ``/uwb/cir`` and the TWR range on ``/uwb/range`` (no reflections, no sigma,
no anchor position: that is CIR processing's and the operator's), stamped alike at the poll's
reception. A frame whose leading edge clears no threshold is lost, and so is its exchange.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np

from wais_ros.core.messages import MessageKit, header
from wais_ros.core.subcarriers import SPEED_OF_LIGHT
from wais_ros.core.time import NS_PER_S
from wais_ros.core.uwb import (
    UWB_CIR,
    UWB_RANGE,
    UwbCirSample,
    UwbRangeMeasurement,
    uwb_cir_msg,
    uwb_range_msg,
)
from wais_ros.tools.sim.floorplan import FloorPlan
from wais_ros.tools.sim.motion import DrivenPath
from wais_ros.tools.sim.uwb import (
    SAMPLE_PERIOD_S,
    accumulate,
    antenna_delay_taps,
    ds_twr_range,
    leading_edge,
    timestamp_error_s,
    uwb_paths,
)
from wais_ros.tools.sim.uwb_spec import UwbSpec, tag_world_positions

#: a message of the simulated recording, ``(stamp_ns, priority, tiebreak, topic, msgtype,
#: payload)``: sorted on the first three; what the payload is goes with the topic
Event = tuple[int, int, int, str, str, Any]

WALL_MAP = "rf_msgs/msg/WallMap"


def uwb_plan(spec: UwbSpec, plan: FloorPlan, wall_materials: list[str]) -> FloorPlan:
    """The floor plan with UWB's losses of each wall's material."""
    mats = [spec.materials[m] for m in wall_materials]
    return FloorPlan(
        plan.start,
        plan.end,
        np.array([m.penetration_db for m in mats], dtype=np.float64).reshape(-1),
        np.array([m.reflection_db for m in mats], dtype=np.float64).reshape(-1),
    )


def wall_lines(plan: FloorPlan) -> list[tuple[str, float, float, float]]:
    """``(id, a, b, c)`` of each wall's line ``a x + b y + c = 0``, ``a^2 + b^2 = 1``."""
    e = plan.end - plan.start
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
    c = -np.sum(n * plan.start, axis=1)
    return [(f"wall{i}", float(n[i, 0]), float(n[i, 1]), float(c[i])) for i in range(len(c))]


def wall_map_msg(kit: MessageKit, stamp_ns: int, frame_id: str, plan: FloorPlan) -> object:
    """The true walls as ``rf_msgs/WallMap`` (sigma 0: exact)."""

    def point(xy: np.ndarray) -> object:
        return kit.new("geometry_msgs/msg/Point", x=float(xy[0]), y=float(xy[1]), z=0.0)

    walls = [
        kit.new(
            "rf_msgs/msg/Wall",
            id=wid,
            a=a,
            b=b,
            c=c,
            start=point(plan.start[i]),
            end=point(plan.end[i]),
            sigma=0.0,
        )
        for i, (wid, a, b, c) in enumerate(wall_lines(plan))
    ]
    return kit.new(WALL_MAP, header=header(kit, stamp_ns, frame_id), walls=walls)


@dataclass
class UwbExchanges:
    """What one window of exchanges produced (arrays over the kept exchanges)."""

    stamp_ns: np.ndarray
    anchor: np.ndarray  # anchor index
    cir: np.ndarray  # (K, 1016) the poll's accumulator at the tag
    first_path_index: np.ndarray
    range_m: np.ndarray


class UwbLink:
    """The schedule, the clocks and the receptions of every anchor-tag exchange of a run."""

    def __init__(
        self,
        spec: UwbSpec,
        plan: FloorPlan,
        excess_delay_m: np.ndarray,
        duration_s: float,
        rng: np.random.Generator,
    ) -> None:
        self.spec, self.plan, self.excess = spec, plan, excess_delay_m
        self.rng = rng
        n = len(spec.anchors)
        period = spec.beacon_period_s
        cycles = np.arange(int(np.ceil(duration_s / period)) + 1)
        start = rng.uniform(0.0, period)
        times = start + cycles[:, None] * period + np.arange(n)[None, :] * (period / n)
        anchors = np.broadcast_to(np.arange(n), times.shape)
        keep = times < duration_s - 1e-6  # the poll arrives (ns later) within the run too
        self.times, self.anchor_of = times[keep], anchors[keep]
        # crystal offsets (ppm): anchors first, the tag last; a random walk on top
        self.ppm0 = rng.normal(0.0, spec.radio.clock_ppm, n + 1)
        self._last_t, self._walk = 0.0, np.zeros(n + 1)
        self.calibration = antenna_delay_taps(spec.radio)
        self.lost = 0  # exchanges with a frame whose first path cleared no threshold
        self.written = 0  # ranges written

    def clock_ppm(self, times: np.ndarray) -> np.ndarray:
        """``(len(times), n + 1)`` each device's crystal offset at ``times`` (a random walk)."""
        steps = np.diff(np.r_[self._last_t, times])
        walk = self.rng.standard_normal((len(times), len(self.ppm0))) * (
            self.spec.radio.clock_walk_ppm * np.sqrt(np.maximum(steps, 0.0))[:, None]
        )
        offsets = self._walk + np.cumsum(walk, axis=0)
        if len(times):
            self._last_t, self._walk = float(times[-1]), offsets[-1]
        ppm: np.ndarray = self.ppm0 + offsets
        return ppm

    def exchange(self, w0: float, w1: float, truth: DrivenPath, start_ns: int) -> UwbExchanges:
        """Every exchange within ``[w0, w1)`` s at the tag's true positions on ``truth``."""
        sel = (self.times >= w0) & (self.times < w1)
        times, anchor_of = self.times[sel], self.anchor_of[sel]
        radio = self.spec.radio
        ppm = self.clock_ppm(times)
        xy, yaw = truth.at(times)
        tags = tag_world_positions(self.spec.tag, xy, yaw)
        n = len(times)
        cir = np.zeros((n, 0), dtype=np.complex128)
        fp, rng_m, tof = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n)
        errors = np.full((3, n), np.nan)
        for a, spec in enumerate(self.spec.anchors):
            rows = np.flatnonzero(anchor_of == a)
            if not len(rows):
                continue
            paths = uwb_paths(np.array(spec.position), tags[rows], self.plan, self.excess, radio)
            receptions = [accumulate(paths, len(rows), radio, self.rng) for _ in range(3)]
            if cir.shape[1] == 0:
                cir = np.zeros((n, receptions[0].cir.shape[1]), dtype=np.complex128)
            cir[rows] = receptions[0].cir
            fp[rows] = leading_edge(receptions[0].cir, radio)
            for k, acc in enumerate(receptions):
                errors[k, rows] = timestamp_error_s(acc, radio, self.calibration)
            shortest = np.full(len(rows), np.inf)
            np.minimum.at(shortest, paths.frame, paths.length_m)
            tof[rows] = shortest / SPEED_OF_LIGHT
            rng_m[rows] = ds_twr_range(
                tof[rows], tuple(errors[:, rows]), ppm[rows, a], ppm[rows, -1], radio
            )
        ok = np.isfinite(rng_m)
        self.lost += int((~ok).sum())
        stamps = start_ns + np.round((times + tof) * NS_PER_S).astype(np.int64)
        return UwbExchanges(stamps[ok], anchor_of[ok], cir[ok], fp[ok], rng_m[ok])

    def events(self, w0: float, w1: float, truth: DrivenPath, start_ns: int) -> list[Event]:
        """``(stamp, priority, tiebreak, topic, msgtype, (builder, item))`` of the window."""
        ex = self.exchange(w0, w1, truth, start_ns)
        self.written += len(ex.stamp_ns)
        out: list[Event] = []
        tag, frame_id = self.spec.tag.id, self.spec.frame_id
        for i in range(len(ex.stamp_ns)):
            stamp, anchor_id = int(ex.stamp_ns[i]), self.spec.anchors[ex.anchor[i]].id
            if self.spec.record_cir:
                sample = UwbCirSample(
                    stamp,
                    anchor_id,
                    tag,
                    SAMPLE_PERIOD_S,
                    ex.cir[i],
                    ex.first_path_index[i],
                    frame_id,
                )
                out.append(
                    (stamp, 4, int(ex.anchor[i]), "/uwb/cir", UWB_CIR, (uwb_cir_msg, sample))
                )
            measurement = UwbRangeMeasurement(
                stamp, anchor_id, tag, float(ex.range_m[i]), frame_id=frame_id
            )
            out.append(
                (stamp, 5, int(ex.anchor[i]), "/uwb/range", UWB_RANGE, (uwb_range_msg, measurement))
            )
        return out
