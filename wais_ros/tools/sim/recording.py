"""Where a simulated recording goes: a rosbag2 directory or a WAIS-style ROS 1 ``.bag``.

Both are written through the same message kit interface as everything else, so the messages are
built by ``wais_ros.core.messages`` alone. Beside the recording goes the params file a user needs to
run the pipeline on it.
"""

from pathlib import Path
from typing import Any

from wais_ros.core.bags.io import STORAGES, BagWriter, Ros1BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.bags.types import ros1_typestore
from wais_ros.core.errors import WaisError
from wais_ros.tools.outputs import write_params_output
from wais_ros.tools.sim.scenario import Scenario
from wais_ros.tools.sim.uwb_spec import anchor_parameter


class Ros1Kit(RosbagsKit):
    """Builds ROS 1 (Noetic) messages: the same fields, plus the sequence number of headers."""

    def __init__(self) -> None:
        super().__init__(ros1_typestore())

    def new(self, msgtype: str, **fields: Any) -> Any:
        if msgtype == "std_msgs/msg/Header":
            fields.setdefault("seq", 0)
        return super().new(msgtype, **fields)


def output_paths(out: str | Path, ros1: bool) -> tuple[Path, Path]:
    """``(recording, params file)``: ``BAG/`` and ``BAG/params.yaml``, or ``X.bag`` and
    ``X.params.yaml`` beside it for ROS 1."""
    out = Path(out)
    if not ros1:
        return out, out / "params.yaml"
    if out.suffix != ".bag":
        out = out.with_name(out.name + ".bag")
    return out, out.with_name(out.stem + ".params.yaml")


def open_recording(path: Path, storage: str, ros1: bool) -> tuple[Any, RosbagsKit]:
    """A writer (a context manager with ``write``) and the kit that builds its messages."""
    if ros1:
        return Ros1BagWriter(path), Ros1Kit()
    if storage not in STORAGES:
        raise WaisError(f"unknown storage '{storage}' (use mcap or sqlite3)")
    writer = BagWriter(path, storage=storage)
    return writer, RosbagsKit(writer.store)


def params_for(scenario: Scenario) -> dict[str, Any]:
    """The parameters the pipeline needs for this scenario's radio and building."""
    radio = scenario.radio
    graph: dict[str, Any] = {"radio_pose": [float(v) for v in radio.radio_pose]}
    if scenario.ap_mount_height > 0.0:  # the operator's tape measure: APs above the radio
        graph["ap_height"] = round(scenario.ap_mount_height - float(radio.radio_pose[2]), 3)
    params = {
        "csi_node": {"ros__parameters": {"rx_id": radio.rx_id}},
        "processing_node": {
            "ros__parameters": {
                "rx_position": [float(v) for v in radio.rx_position],
                "chip_quirks": radio.chip_quirks,
                "rssi_threshold": float(radio.rssi_threshold),
            }
        },
        "wifi_graph_node": {"ros__parameters": graph},
    }
    if scenario.uwb is not None:  # the operator's survey of the anchors, the tag's mounting
        tag = scenario.uwb.tag
        survey = {
            "anchors": anchor_parameter(scenario.uwb),
            "tag_pose": [float(v) for v in tag.pose],
        }
        graph.update(survey)  # both nodes fuse the ranges: both get the survey
        params["uwb_node"] = {"ros__parameters": {**survey, "tag_id": tag.id}}
    return params


def write_params(path: Path, scenario: Scenario, seed: int, recording: Path) -> None:
    """The params file for running the pipeline on the recording (ROS 2 --params-file YAML),
    whole or not at all: a WaisError (and no recording) when it cannot be written."""
    calibrated = "calibrated" if scenario.radio.hardware_seed is None else "UNCALIBRATED"
    head = (
        f"# Parameters for the simulated recording of scenario '{scenario.name}' (seed {seed}).\n"
        f"# The radio is {calibrated}"
        + (
            ": add processing_node compensation_dir from `wais calibrate`.\n"
            if scenario.radio.hardware_seed is not None
            else ".\n"
        )
    )
    write_params_output(recording, path, head, params_for(scenario))
