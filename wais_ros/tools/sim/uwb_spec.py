"""The ``uwb:`` section of a scenario: UWB anchors, the tag on the robot, their radios.

The anchors and tags live in the scenario's floor plan: the same walls reflect UWB and Wi-Fi,
with UWB's own losses per material (``uwb.materials``; a material not listed there keeps its
Wi-Fi losses and delays nothing). The anchors range with the tag in turn (TDMA), each once
per ``beacon_period_s`` (the UWB paper: a beacon every 0.3 s).
"""

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from wais_ros.tools.sim.sections import Section
from wais_ros.tools.sim.uwb import UwbRadioSpec


@dataclass(frozen=True)
class UwbMaterial:
    """How a wall material treats UWB: loss through it, on reflection, and its excess delay."""

    penetration_db: float
    reflection_db: float
    excess_delay_m: float


@dataclass(frozen=True)
class UwbAnchorSpec:
    """A fixed UWB anchor at a surveyed position in ``map``."""

    id: str
    position: tuple[float, float, float]


@dataclass(frozen=True)
class UwbTagSpec:
    """A UWB tag on the robot: its pose in ``base_link`` (x, y, z, roll, pitch, yaw)."""

    id: str
    pose: tuple[float, ...]


@dataclass(frozen=True)
class UwbSpec:
    """Everything UWB in a scenario."""

    anchors: tuple[UwbAnchorSpec, ...]
    tag: UwbTagSpec
    materials: dict[str, UwbMaterial]
    radio: UwbRadioSpec
    beacon_period_s: float
    #: write /uwb/cir (the full accumulator, ~16 kB per exchange) as well as /uwb/range
    record_cir: bool
    #: the tag's frame (UwbRange.header.frame_id)
    frame_id: str


def _radio(section: Section) -> UwbRadioSpec:
    """The radio's fields, each optional (the defaults are a DWM1001 on channel 5)."""
    values: dict[str, Any] = {}
    for f in dataclasses.fields(UwbRadioSpec):
        if f.name not in section.data:
            continue
        if isinstance(f.default, int) and not isinstance(f.default, bool):
            values[f.name] = section.integer(f.name)
        else:
            values[f.name] = section.number(f.name, low=0.0 if f.name != "tx_power_dbm" else None)
    unknown = sorted(set(section.data) - {f.name for f in dataclasses.fields(UwbRadioSpec)})
    if unknown:
        raise section.fail(unknown[0], "unknown radio field")
    radio = UwbRadioSpec(**values)
    if radio.reflection_order not in (0, 1, 2):
        raise section.fail("reflection_order", f"must be 0, 1 or 2, got {radio.reflection_order}")
    return radio


def uwb_from_section(top: Section, materials: dict[str, Any], inside: Any) -> UwbSpec:
    """A validated :class:`UwbSpec` from the scenario's top-level section (``top.section``).

    ``materials`` are the floor's materials (name -> Material); ``inside(point)`` tells
    whether a plan point is on the floor.
    """
    u = top.section("uwb")
    mats = u.section("materials")
    unknown = sorted(set(mats.data) - set(materials))
    if unknown:
        raise mats.fail(unknown[0], "not a material of the floor (see materials:)")
    uwb_materials = {}
    for name, wifi in materials.items():
        m = mats.section(name)
        uwb_materials[name] = UwbMaterial(
            penetration_db=m.number("penetration_db", wifi.penetration_db, 0.0),
            reflection_db=m.number("reflection_db", wifi.reflection_db, 0.0),
            excess_delay_m=m.number("excess_delay_m", 0.0, 0.0),
        )
    anchors, ids = [], set()
    for a in u.items("anchors"):
        anchor_id = a.text("id")
        if anchor_id in ids or "=" in anchor_id or "," in anchor_id:
            raise a.fail("id", f"{anchor_id!r} listed twice or holds '=' or ','")
        ids.add(anchor_id)
        position = a.vector("position", 3)
        if not inside(position):
            raise a.fail("position", f"{list(position)} is outside the floor")
        anchors.append(UwbAnchorSpec(anchor_id, position))
    t = u.section("tag")
    tag = UwbTagSpec(t.text("id", "T0"), t.vector("pose", 6, [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]))
    if tag.id in ids:
        raise t.fail("id", f"{tag.id!r} is already an anchor's id")
    return UwbSpec(
        anchors=tuple(anchors),
        tag=tag,
        materials=uwb_materials,
        radio=_radio(u.section("radio")),
        beacon_period_s=u.number("beacon_period_s", 0.3, 0.0, strict=True),
        record_cir=bool(u.get("record_cir", True)),
        frame_id=u.text("frame_id", "uwb_tag"),
    )


def anchor_parameter(spec: UwbSpec) -> list[str]:
    """The anchors as uwb_node's ``anchors`` parameter: ``"ID=x,y,z"`` each."""
    return [f"{a.id}=" + ",".join(f"{v:g}" for v in a.position) for a in spec.anchors]


def tag_world_positions(tag: UwbTagSpec, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """``(F, 3)`` where the tag is in ``map`` for planar robot poses (roll, pitch = 0)."""
    c, s = np.cos(yaw), np.sin(yaw)
    x = xy[:, 0] + c * tag.pose[0] - s * tag.pose[1]
    y = xy[:, 1] + s * tag.pose[0] + c * tag.pose[1]
    return np.column_stack([x, y, np.full(len(x), tag.pose[2])])
