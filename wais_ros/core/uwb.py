"""UWB measurements (a CIR, a two-way range) and their ``rf_msgs`` messages; the anchors list.

The UWB counterpart of ``measurements`` + ``messages`` for Wi-Fi: plain numpy dataclasses that
the algorithms use, and the one conversion to and from ``rf_msgs/UwbCir`` and
``rf_msgs/UwbRange`` through a :class:`~wais_ros.core.messages.MessageKit` (rclpy or rosbags).
"""

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wais_ros.core.errors import ConfigError
from wais_ros.core.messages import MessageKit, header
from wais_ros.core.time import stamp_to_ns

UWB_CIR = "rf_msgs/msg/UwbCir"
UWB_RANGE = "rf_msgs/msg/UwbRange"
#: an anchor whose position is unknown (to be estimated)
UNKNOWN_POSITION = np.full(3, np.nan)
#: metres from the map origin: an anchor further out is a bad value, not a place
MAX_COORDINATE_M = 1.0e6


@dataclass
class UwbCirSample:
    """One channel impulse response as the receiver reported it."""

    stamp_ns: int
    anchor_id: str
    tag_id: str
    sample_period_s: float
    cir: np.ndarray  # complex128, tap 0 first
    first_path_index: float = math.nan  # the chip's own, taps; NaN = none given
    frame_id: str = ""


@dataclass
class UwbRangeMeasurement:
    """One two-way range with the reflections found in its CIR."""

    stamp_ns: int
    anchor_id: str
    tag_id: str
    range_m: float
    range_sigma_m: float = 0.0  # 0 = unknown
    anchor_position: np.ndarray = field(default_factory=lambda: UNKNOWN_POSITION.copy())
    reflection_excess_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reflection_power_db: np.ndarray = field(default_factory=lambda: np.zeros(0))
    frame_id: str = ""


def uwb_cir_msg(kit: MessageKit, s: UwbCirSample) -> Any:
    """A ``UwbCir`` message."""
    cir = np.asarray(s.cir, dtype=np.complex128)
    return kit.new(
        UWB_CIR,
        header=header(kit, s.stamp_ns, s.frame_id),
        anchor_id=s.anchor_id,
        tag_id=s.tag_id,
        sample_period=float(s.sample_period_s),
        first_path_index=float(s.first_path_index),
        cir_real=kit.f64(np.ascontiguousarray(cir.real)),
        cir_imag=kit.f64(np.ascontiguousarray(cir.imag)),
    )


def cir_from_msg(msg: Any) -> UwbCirSample:
    """A :class:`UwbCirSample` from a ``UwbCir`` (ValueError when real and imag sizes differ)."""
    real = np.asarray(msg.cir_real, dtype=np.float64)
    imag = np.asarray(msg.cir_imag, dtype=np.float64)
    if real.size != imag.size:
        raise ValueError(f"cir_real/cir_imag hold {real.size}/{imag.size} values")
    return UwbCirSample(
        stamp_ns=stamp_to_ns(msg.header.stamp),
        anchor_id=str(msg.anchor_id),
        tag_id=str(msg.tag_id),
        sample_period_s=float(msg.sample_period),
        cir=real + 1j * imag,
        first_path_index=float(msg.first_path_index),
        frame_id=str(msg.header.frame_id),
    )


def uwb_range_msg(kit: MessageKit, r: UwbRangeMeasurement) -> Any:
    """A ``UwbRange`` message."""
    x, y, z = (float(v) for v in r.anchor_position)
    return kit.new(
        UWB_RANGE,
        header=header(kit, r.stamp_ns, r.frame_id),
        anchor_id=r.anchor_id,
        tag_id=r.tag_id,
        range=float(r.range_m),
        range_sigma=float(r.range_sigma_m),
        anchor_position=kit.new("geometry_msgs/msg/Point", x=x, y=y, z=z),
        reflection_excess=kit.f64(np.asarray(r.reflection_excess_m, dtype=np.float64)),
        reflection_power=kit.f64(np.asarray(r.reflection_power_db, dtype=np.float64)),
    )


def range_from_msg(msg: Any) -> UwbRangeMeasurement:
    """A :class:`UwbRangeMeasurement` from a ``UwbRange`` (ValueError on unequal reflections)."""
    excess = np.asarray(msg.reflection_excess, dtype=np.float64)
    power = np.asarray(msg.reflection_power, dtype=np.float64)
    if excess.size != power.size:
        raise ValueError(f"reflection_excess/power hold {excess.size}/{power.size} values")
    p = msg.anchor_position
    return UwbRangeMeasurement(
        stamp_ns=stamp_to_ns(msg.header.stamp),
        anchor_id=str(msg.anchor_id),
        tag_id=str(msg.tag_id),
        range_m=float(msg.range),
        range_sigma_m=float(msg.range_sigma),
        anchor_position=np.array([p.x, p.y, p.z], dtype=np.float64),
        reflection_excess_m=excess,
        reflection_power_db=power,
        frame_id=str(msg.header.frame_id),
    )


def parse_anchors(entries: list[str]) -> dict[str, np.ndarray]:
    """The ``anchors`` parameter (``"ID=x,y,z"`` each, map frame, metres) as ID -> position.

    ConfigError naming the entry when one is malformed, not finite, beyond ``MAX_COORDINATE_M``
    (the one check of uwb_node and wifi_graph_node, both at start-up), or when an ID repeats.
    """
    anchors: dict[str, np.ndarray] = {}
    for entry in entries:
        name, sep, coords = entry.partition("=")
        name = name.strip()
        try:
            position = np.array([float(v) for v in coords.split(",")], dtype=np.float64)
        except ValueError:
            position = np.zeros(0)
        if not sep or not name or position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ConfigError(f"anchors: {entry!r} is not 'ID=x,y,z' (metres)")
        if np.any(np.abs(position) > MAX_COORDINATE_M):
            raise ConfigError(
                f"anchors: {entry!r} is more than {MAX_COORDINATE_M:g} m from the map origin"
            )
        if name in anchors:
            raise ConfigError(f"anchors: {name!r} is given twice")
        anchors[name] = position
    return anchors
