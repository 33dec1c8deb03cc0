"""Scenario files: a building, its access points, the radio, the robot's route and odometry.

A scenario is a readable YAML file (``config/scenarios/NAME.yaml``) that a user copies and edits
into their own building. ``extends: OTHER`` starts from another scenario and overrides what the
file lists (mappings merge, lists replace), so ``office-calibrated`` is ``office`` with a
different radio. Every problem is a :class:`ConfigError` naming the field.
"""

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from wais_ros.core.errors import WaisError
from wais_ros.core.measurements import mac_from_str
from wais_ros.core.subcarriers import supported_bandwidths
from wais_ros.tools.sim.drift_models import drift_parameters
from wais_ros.tools.sim.floorplan import FloorPlan, crossings
from wais_ros.tools.sim.scenario_files import read_raw, resolve_scenario_path, scenario_dir
from wais_ros.tools.sim.sections import Section
from wais_ros.tools.sim.uwb_spec import UwbSpec, uwb_from_section


@dataclass(frozen=True)
class Material:
    """How a wall material treats a ray: loss through it and loss on reflection off it (dB)."""

    name: str
    penetration_db: float
    reflection_db: float


@dataclass(frozen=True)
class Wall:
    """A vertical wall from floor to ceiling along a segment of the floor plan."""

    start: tuple[float, float]
    end: tuple[float, float]
    material: str


@dataclass(frozen=True)
class AccessPointSpec:
    """A transmitter: where it is, on which channel, how loud and how often it sends."""

    mac: str
    position: tuple[float, float, float]
    channel: int
    bandwidth: int
    tx_power_dbm: float
    packet_rate_hz: float


@dataclass(frozen=True)
class RadioSpec:
    """The receiver on the robot: array, mounting, hardware imperfections, sensitivity."""

    rx_id: str
    frame_id: str
    rx_position: tuple[float, ...]
    radio_pose: tuple[float, ...]
    #: seeds the fixed per-antenna phase offsets of this radio; None = a calibrated radio
    hardware_seed: int | None
    chip_quirks: str
    rssi_threshold: float
    noise_figure_db: float
    sensitivity_dbm: float
    detection_delay_ns: float
    agc_step_db: float
    rssi_jitter_db: float
    random_loss: float
    burst_enter: float
    burst_exit: float


@dataclass(frozen=True)
class ChannelSpec:
    """Propagation: image-source order, log-distance exponent and shadowing."""

    reflection_order: int
    path_loss_exponent: float
    shadowing_db: float
    shadowing_distance_m: float


@dataclass(frozen=True)
class RobotSpec:
    """The route (waypoints driven in a loop) and how the robot drives it."""

    route: tuple[tuple[float, float], ...]
    speed_range: tuple[float, float]
    acceleration: float
    yaw_rate: float
    yaw_acceleration: float
    stop_probability: float
    stop_duration_s: tuple[float, float]
    alternate: bool


@dataclass(frozen=True)
class OdometrySpec:
    """Which drift model the odometry follows, at what rate, with which overrides."""

    model: str
    rate_hz: float
    overrides: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    """Everything a simulated recording is made from (and nothing of a run seed)."""

    name: str
    description: str
    duration_s: float
    start_time_s: float
    floor_origin: tuple[float, float]
    floor_size: tuple[float, float]
    materials: dict[str, Material]
    walls: tuple[Wall, ...]
    access_points: tuple[AccessPointSpec, ...]
    radio: RadioSpec
    channel: ChannelSpec
    robot: RobotSpec
    odometry: OdometrySpec
    #: what the robot's operator knows of the building: the APs' mounting height above the
    #: floor (m; 0 = not known), for wifi_graph_node's ap_height
    ap_mount_height: float = 0.0
    source: str = ""
    #: UWB anchors and tags (the ``uwb:`` section), None without one
    uwb: UwbSpec | None = None


ODOMETRY_MODELS = ("vio", "lio", "wheel")
CHIP_QUIRKS = ("none", "bcm4366c0")


def list_scenarios() -> dict[str, str]:
    """``{name: one-line description}`` of the shipped scenarios."""
    out = {}
    for path in sorted(scenario_dir().glob("*.yaml")):
        try:
            out[path.stem] = load_scenario(path).description
        except WaisError as exc:
            out[path.stem] = f"(invalid: {exc})"
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A validated :class:`Scenario` from a shipped name or a YAML path."""
    path = resolve_scenario_path(name_or_path)
    return scenario_from_mapping(read_raw(path), source=str(path), default_name=path.stem)


# ----------------------------------------------------------------------------- validation


def _inside(
    point: tuple[float, ...],
    origin: tuple[float, ...],
    size: tuple[float, ...],
    tol: float = 1e-9,
) -> bool:
    return all(origin[i] - tol <= point[i] <= origin[i] + size[i] + tol for i in range(2))


def scenario_from_mapping(
    raw: dict[str, Any], source: str = "<scenario>", default_name: str = ""
) -> Scenario:
    """A validated :class:`Scenario` from a parsed scenario file."""
    top = Section(raw, "", source)
    floor = top.section("floor")
    origin = floor.vector("origin", 2, [0.0, 0.0])
    size = floor.vector("size", 2)
    if min(size) <= 0:
        raise floor.fail("size", f"must be positive, got {list(size)}")
    ap_mount_height = floor.number("ap_mount_height", 0.0, 0.0)

    materials = {}
    mats = top.section("materials")
    for name in mats.data:
        m = mats.section(name)
        materials[name] = Material(
            name, m.number("penetration_db", low=0.0), m.number("reflection_db", low=0.0)
        )

    walls = []
    for w in floor.items("walls"):
        start, end = w.vector("from", 2), w.vector("to", 2)
        if np.hypot(end[0] - start[0], end[1] - start[1]) < 1e-6:
            raise w.fail("to", "wall has zero length (from == to)")
        for key, p in (("from", start), ("to", end)):
            if not _inside(p, origin, size):
                raise w.fail(key, f"{list(p)} is outside the floor")
        material = w.text("material")
        if material not in materials:
            raise w.fail("material", f"unknown material '{material}' (see materials:)")
        walls.append(Wall(start, end, material))

    aps = []
    macs = set()
    on_floor = partial(_inside, origin=origin, size=size)
    uwb = uwb_from_section(top, materials, on_floor) if "uwb" in raw else None
    for a in top.items("access_points") if uwb is None or raw.get("access_points") else []:
        mac = a.text("mac")
        try:
            mac_from_str(mac)
        except ValueError as exc:
            raise a.fail("mac", f"not a MAC address: {mac!r}") from exc
        if mac.lower() in macs:
            raise a.fail("mac", f"{mac} listed twice")
        macs.add(mac.lower())
        position = a.vector("position", 3)
        if not _inside(position, origin, size):
            raise a.fail("position", f"{list(position)} is outside the floor")
        bandwidth = a.integer("bandwidth", 80)
        if bandwidth not in supported_bandwidths():
            raise a.fail("bandwidth", f"must be 20, 40 or 80, got {bandwidth}")
        channel = a.integer("channel", 42)
        if not 1 <= channel <= 196:
            raise a.fail("channel", f"not a Wi-Fi channel: {channel}")
        aps.append(
            AccessPointSpec(
                mac=mac.lower(),
                position=position,
                channel=channel,
                bandwidth=bandwidth,
                tx_power_dbm=a.number("tx_power_dbm", 18.0),
                packet_rate_hz=a.number("packet_rate_hz", 4.0, 0.0, strict=True),
            )
        )

    r = top.section("radio")
    rx_position = r.vector("rx_position")
    if len(rx_position) < 4 or len(rx_position) % 2:
        raise r.fail("rx_position", "must list x,y for at least 2 antennas")
    seed = r.get("hardware_seed", "absent")
    if seed == "absent":
        seed = None
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise r.fail("hardware_seed", f"must be an integer or null, got {seed!r}")
    radio = RadioSpec(
        rx_id=r.text("rx_id", "wais"),
        frame_id=r.text("frame_id", "wifi_radio"),
        rx_position=rx_position,
        radio_pose=r.vector("radio_pose", 6, [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]),
        hardware_seed=seed,
        chip_quirks=r.text("chip_quirks", "none", CHIP_QUIRKS),
        rssi_threshold=r.number("rssi_threshold", -65.0),
        noise_figure_db=r.number("noise_figure_db", 7.0, 0.0),
        sensitivity_dbm=r.number("sensitivity_dbm", -82.0),
        detection_delay_ns=r.number("detection_delay_ns", 150.0, 0.0),
        agc_step_db=r.number("agc_step_db", 1.0, 0.0),
        rssi_jitter_db=r.number("rssi_jitter_db", 1.0, 0.0),
        random_loss=r.fraction("random_loss", 0.02),
        burst_enter=r.fraction("burst_enter", 0.01),
        burst_exit=r.fraction("burst_exit", 0.3),
    )
    if radio.burst_enter > 0 and radio.burst_exit <= 0:
        raise r.fail("burst_exit", "must be > 0 when burst_enter > 0 (bursts must end)")

    c = top.section("channel")
    order = c.integer("reflection_order", 1)
    if order not in (0, 1, 2):
        raise c.fail("reflection_order", f"must be 0 (direct only), 1 or 2, got {order}")
    channel_spec = ChannelSpec(
        reflection_order=order,
        path_loss_exponent=c.number("path_loss_exponent", 2.0, 0.0, strict=True),
        shadowing_db=c.number("shadowing_db", 3.0, 0.0),
        shadowing_distance_m=c.number("shadowing_distance_m", 3.0, 0.0, strict=True),
    )

    b = top.section("robot")
    route = []
    for i, p in enumerate(b.get("route")):
        ok = isinstance(p, list | tuple) and len(p) == 2
        ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in p)
        if not ok:
            raise b.fail(f"route[{i}]", f"must be [x, y], got {p!r}")
        if not _inside(p, origin, size):
            raise b.fail(f"route[{i}]", f"{list(p)} is outside the floor")
        route.append((float(p[0]), float(p[1])))
    if not route:
        raise b.fail("route", "needs a waypoint (one: the robot stands there)")
    plan = FloorPlan.from_walls(walls, materials)
    points = np.array(route)
    blocked = crossings(points, np.roll(points, -1, axis=0), plan).any(axis=-1)
    if plan.n_walls and blocked.any():
        i = int(np.flatnonzero(blocked)[0])
        j = (i + 1) % len(route)
        raise b.fail(f"route[{i}]", f"the way to route[{j}] passes through a wall")
    speed = b.vector("speed_range", 2, [0.3, 1.0])
    if not 0 < speed[0] <= speed[1]:
        raise b.fail("speed_range", f"must be 0 < low <= high, got {list(speed)}")
    stop = b.vector("stop_duration_s", 2, [1.0, 4.0])
    if not 0 <= stop[0] <= stop[1]:
        raise b.fail("stop_duration_s", f"must be 0 <= low <= high, got {list(stop)}")
    robot = RobotSpec(
        route=tuple(route),
        speed_range=speed,
        acceleration=b.number("acceleration", 0.5, 0.0, strict=True),
        yaw_rate=b.number("yaw_rate", 0.8, 0.0, strict=True),
        yaw_acceleration=b.number("yaw_acceleration", 1.5, 0.0, strict=True),
        stop_probability=b.fraction("stop_probability", 0.15),
        stop_duration_s=stop,
        alternate=bool(b.get("alternate", False)),
    )

    o = top.section("odometry")
    overrides = o.get("overrides", {}) or {}
    if not isinstance(overrides, dict):
        raise o.fail("overrides", "must be a mapping")
    odometry = OdometrySpec(
        model=o.text("model", "vio", ODOMETRY_MODELS),
        rate_hz=o.number("rate_hz", 20.0, 0.0, strict=True),
        overrides=dict(overrides),
    )
    try:
        drift_parameters(odometry.model, odometry.overrides)
    except ValueError as exc:
        raise o.fail("overrides", str(exc)) from exc

    return Scenario(
        name=top.text("name", default_name or "scenario"),
        description=str(top.get("description", "")).strip(),
        duration_s=top.number("duration_s", low=0.0, strict=True),
        start_time_s=top.number("start_time_s", 1_700_000_000.0, 0.0),
        floor_origin=origin,
        floor_size=size,
        materials=materials,
        walls=tuple(walls),
        access_points=tuple(aps),
        radio=radio,
        channel=channel_spec,
        robot=robot,
        odometry=odometry,
        ap_mount_height=ap_mount_height,
        source=source,
        uwb=uwb,
    )
