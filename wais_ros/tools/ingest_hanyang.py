"""``wais ingest --format hanyang DIR``: the Hanyang outdoor UWB dataset (2024) -> rosbag2.

A ``dynamic/..._Case_N`` folder of github cucudasluv/UWB-dataset (Apache-2.0): ``A<id>.csv``
per anchor (``%time`` ns, anchor id, anchor x, y, z, ``distanceFromTag`` m, RSSI), a DW1000
range from each of 4 anchors at ~10 Hz; ``trajectory.csv`` the RTK ground truth (ns, x, y, z,
heading in degrees) in the anchors' local frame. Written: ``/uwb/range`` (anchor ``A<id>``,
tag ``T0``, the anchor's surveyed position from its file), ``/ground_truth`` (``base_link`` in
``map``: the RTK antenna, z as measured) and ``BAG/params.yaml`` with the anchors as uwb_node's
``anchors`` and the tag ``TAG_HEIGHT_M`` above ``base_link`` (the dataset's static runs hold the
tag 1.0 m up; its RTK z only varies by the ground's slope).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import quaternion_from_yaw
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg
from wais_ros.core.uwb import UWB_RANGE, UwbRangeMeasurement, uwb_range_msg

ODOMETRY = "nav_msgs/msg/Odometry"
#: the tag above the ground truth's point (the static runs: tag at 100 cm)
TAG_HEIGHT_M = 1.0
#: the authors' RMSE (RMSD_results.txt) of Trajectory A, case 1: (LS, ESKF) 2D, metres
AUTHORS_RMSE_2D = {"LOS": (1.038, 1.116), "NLOS": (0.978, 0.938)}


@dataclass
class HanyangData:
    """One dynamic case: the ranges in stamp order, the ground truth, the anchors."""

    ranges: list[UwbRangeMeasurement]
    truth: list[OdometrySample]
    anchors: dict[str, np.ndarray]


def _csv(path: Path, columns: int) -> np.ndarray:
    try:
        table = np.genfromtxt(path, delimiter=",", skip_header=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise WaisError(f"cannot read {path}: {exc}") from exc
    if table.shape[1] < columns:
        raise WaisError(f"{path}: expected {columns} columns, got shape {table.shape}")
    return table


def read_hanyang(folder: str | Path) -> HanyangData:
    """The ranges (rows not finite are dropped), ground truth and anchors of one case folder."""
    folder = Path(folder)
    files = sorted(folder.glob("A*.csv"))
    if not files or not (folder / "trajectory.csv").exists():
        raise WaisError(f"{folder}: no A<id>.csv and trajectory.csv (a hanyang dynamic case)")
    ranges, anchors = [], {}
    for path in files:
        table = _csv(path, 7)
        table = table[np.all(np.isfinite(table[:, :7]), axis=1)]
        if len(table) == 0:
            continue
        anchor = f"A{int(table[0, 2])}"
        anchors[anchor] = table[0, 3:6].copy()
        for row in table:
            ranges.append(
                UwbRangeMeasurement(
                    stamp_ns=int(row[0]),
                    anchor_id=anchor,
                    tag_id="T0",
                    range_m=float(row[6]),
                    anchor_position=row[3:6].copy(),
                    frame_id="uwb_tag",
                )
            )
    ranges.sort(key=lambda r: r.stamp_ns)
    gt = _csv(folder / "trajectory.csv", 5)
    truth = [
        OdometrySample(
            round(t),
            np.array([x, y, z]),
            quaternion_from_yaw(float(np.radians(h))),
            frame_id="map",
        )
        for t, x, y, z, h in gt[np.all(np.isfinite(gt[:, :5]), axis=1), :5]
    ]
    return HanyangData(ranges, truth, anchors)


def anchor_parameter(anchors: dict[str, np.ndarray]) -> list[str]:
    """uwb_node's ``anchors``: ``"ID=x,y,z"`` each."""
    return [f"{a}=" + ",".join(f"{v:g}" for v in p) for a, p in sorted(anchors.items())]


def ingest_hanyang(
    folder: str | Path, out: str | Path, storage: str = "mcap"
) -> tuple[dict[str, int], HanyangData]:
    """Write the recording and its params file: the messages written per topic, and the data."""
    data = read_hanyang(folder)
    kit = RosbagsKit()
    events = [(g.stamp_ns, 0, "/ground_truth", g) for g in data.truth]
    events += [(r.stamp_ns, 1, "/uwb/range", r) for r in data.ranges]
    events.sort(key=lambda e: e[:2])
    with BagWriter(out, storage=storage) as writer:
        for stamp, _, topic, item in events:
            if topic == "/uwb/range":
                writer.write(topic, UWB_RANGE, stamp, uwb_range_msg(kit, item))
            else:
                writer.write(topic, ODOMETRY, stamp, odometry_msg(kit, item))
        counts = dict(writer.counts)
    tag_pose = [0.0, 0.0, TAG_HEIGHT_M, 0.0, 0.0, 0.0]
    params = {
        "uwb_node": {
            "ros__parameters": {"anchors": anchor_parameter(data.anchors), "tag_pose": tag_pose}
        }
    }
    head = (
        f"# Parameters for the Hanyang UWB case {Path(folder).name} (wais ingest --format "
        "hanyang).\n# The anchors' surveyed positions; the tag 1.0 m above the RTK point.\n"
    )
    (Path(out) / "params.yaml").write_text(
        head + yaml.safe_dump(params, sort_keys=False, default_flow_style=None)
    )
    return counts, data
