"""``wais ingest --format plaza PREFIX``: the CMU Plaza range-only datasets -> rosbag2.

The gtsam wheel ships them (``gtsam.findExampleDataFile('Plaza2_TD.txt')``): a vehicle with
wheel odometry ranging to 4 fixed beacons, with RTK ground truth. ``PREFIX_DR.txt`` holds one
line per odometry step (t, distance travelled since the previous line in m, heading change in
rad), ``PREFIX_TD.txt`` one line per range (t, sender id, beacon id, range in m) and
``PREFIX_.mat`` (MATLAB, read with scipy) the ground truth ``GT`` (t, x, y, heading) and the
beacons ``TL`` (id, x, y). Written: ``/odom`` (the steps integrated from the start pose in
``odom``), ``/uwb/range`` (anchor ``B<id>``, tag ``T<sender>``, the beacon's surveyed position),
``/ground_truth`` (``base_link`` in ``map``) and ``BAG/params.yaml`` with the beacons as
uwb_node's and wifi_graph_node's ``anchors`` (and the graph's settings, ``GRAPH_PARAMS``).
Plaza2's ``GT`` heading points backwards (its odometry integrates forwards only with the
heading turned by pi): a heading more than 90 deg off the direction of travel (median) is
turned, and said so. The ranges are written as measured: they read ~2.8 m long against the
ground truth (``wais eval`` shows it as ``range_bias_median_m``): 7% long at every distance, a
scale error of the ranging more than a bias.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import quaternion_from_yaw, wrap_angle
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg
from wais_ros.core.uwb import UWB_RANGE, UwbRangeMeasurement, uwb_range_msg

ODOMETRY = "nav_msgs/msg/Odometry"
#: the beacons and the tag stand on the ground in Plaza (no heights given)
HEIGHT_M = 0.0
#: the graph's settings for Plaza (wifi_graph_node): where the vehicle starts among the beacons
#: is unknown (a loose first pose); its ranges scatter by 0.4 m (IQR) around a reading 7% long
#: (a scale error, not a constant bias: ``uwb_range_scale``); ranges 4 Hz, keyframes 3 Hz, so
#: a 30 s lag keeps the update time down
GRAPH_PARAMS = {
    "initial_pose_sigma": [100.0, 100.0, 0.01, 0.01, 0.01, 3.0],
    "bearing_delay": 0.5,
    "fixed_lag": 30.0,
    "uwb_range_sigma": 0.3,
    "uwb_range_scale": True,
}


@dataclass
class PlazaData:
    """The arrays of one Plaza dataset."""

    dr: np.ndarray  # (N, 3) t, distance, heading change
    td: np.ndarray  # (R, 4) t, sender, beacon, range
    gt: np.ndarray  # (G, 4) t, x, y, heading
    beacons: dict[int, np.ndarray]  # id -> (x, y)
    #: pi when the GT heading points against the direction of travel, else 0
    heading_turn: float = 0.0


def _table(path: Path, columns: int) -> np.ndarray:
    try:
        table = np.loadtxt(path, ndmin=2)
    except (OSError, ValueError) as exc:
        raise WaisError(f"cannot read {path}: {exc}") from exc
    if table.shape[1] != columns or not np.all(np.isfinite(table)):
        raise WaisError(f"{path}: expected {columns} finite columns, got shape {table.shape}")
    return table


def read_plaza(prefix: str | Path) -> PlazaData:
    """The dataset at ``PREFIX_DR.txt``, ``PREFIX_TD.txt``, ``PREFIX_.mat``."""
    from scipy.io import loadmat

    prefix = str(prefix)
    mat_path = Path(prefix + "_.mat")
    if not mat_path.exists():
        raise WaisError(f"not found: {mat_path} (PREFIX is the path without _DR.txt/_TD.txt/_.mat)")
    mat = loadmat(mat_path)
    if "GT" not in mat or "TL" not in mat:
        raise WaisError(f"{mat_path} holds no GT and TL arrays: not a Plaza dataset")
    gt, tl = np.asarray(mat["GT"], dtype=np.float64), np.asarray(mat["TL"], dtype=np.float64)
    data = PlazaData(
        dr=_table(Path(prefix + "_DR.txt"), 3),
        td=_table(Path(prefix + "_TD.txt"), 4),
        gt=gt,
        beacons={int(row[0]): row[1:3].copy() for row in tl},
    )
    step = np.diff(gt[:, 1:3], axis=0)
    moving = np.linalg.norm(step, axis=1) > 0.05
    if moving.any():
        travel = np.arctan2(step[moving, 1], step[moving, 0])
        off = np.abs(wrap_angle(travel - gt[1:][moving, 3]))
        data.heading_turn = float(np.pi) if np.median(off) > np.pi / 2 else 0.0
    return data


def _odometry(data: PlazaData) -> list[OdometrySample]:
    """The odometry steps integrated from the origin of ``odom`` (heading first, as driven)."""
    t0 = data.gt[0, 0]
    x = y = yaw = 0.0
    out = [OdometrySample(round(t0 * 1e9), np.zeros(3), quaternion_from_yaw(0.0))]
    for t, distance, turn in data.dr:
        x += distance * np.cos(yaw)
        y += distance * np.sin(yaw)
        yaw += turn
        out.append(OdometrySample(round(t * 1e9), np.array([x, y, 0.0]), quaternion_from_yaw(yaw)))
    return out


def _ground_truth(data: PlazaData) -> list[OdometrySample]:
    return [
        OdometrySample(
            round(t * 1e9),
            np.array([x, y, 0.0]),
            quaternion_from_yaw(float(wrap_angle(h + data.heading_turn))),
            frame_id="map",
        )
        for t, x, y, h in data.gt
    ]


def anchor_id(beacon: int) -> str:
    return f"B{beacon}"


def ingest_plaza(
    prefix: str | Path, out: str | Path, storage: str = "mcap"
) -> tuple[dict[str, int], list[str]]:
    """Write the recording and its params file: the messages written per topic, and notes."""
    data = read_plaza(prefix)
    kit = RosbagsKit()
    events = [(o.stamp_ns, 0, "/odom", o) for o in _odometry(data)]
    events += [(g.stamp_ns, 1, "/ground_truth", g) for g in _ground_truth(data)]
    unknown = 0
    for t, sender, beacon, distance in data.td:
        xy = data.beacons.get(int(beacon))
        if xy is None:
            unknown += 1
            continue
        measurement = UwbRangeMeasurement(
            stamp_ns=round(t * 1e9),
            anchor_id=anchor_id(int(beacon)),
            tag_id=f"T{int(sender)}",
            range_m=float(distance),
            anchor_position=np.array([xy[0], xy[1], HEIGHT_M]),
            frame_id="uwb_tag",
        )
        events.append((measurement.stamp_ns, 2, "/uwb/range", measurement))
    events.sort(key=lambda e: e[:2])
    with BagWriter(out, storage=storage) as writer:
        for stamp, _, topic, item in events:
            if topic == "/uwb/range":
                writer.write(topic, UWB_RANGE, stamp, uwb_range_msg(kit, item))
            else:
                writer.write(topic, ODOMETRY, stamp, odometry_msg(kit, item))
        counts = dict(writer.counts)
    anchors = [
        f"{anchor_id(b)}={xy[0]:.6f},{xy[1]:.6f},{HEIGHT_M:g}"
        for b, xy in sorted(data.beacons.items())
    ]
    params = {
        "uwb_node": {"ros__parameters": {"anchors": anchors, "tag_pose": [0.0] * 6}},
        "wifi_graph_node": {"ros__parameters": {"anchors": list(anchors), **GRAPH_PARAMS}},
    }
    head = (
        f"# Parameters for the Plaza dataset {Path(str(prefix)).name} (wais ingest --format plaza)."
        "\n# The beacons' surveyed positions; ranges read ~2.8 m long (the hardware's bias).\n"
    )
    (Path(out) / "params.yaml").write_text(
        head + yaml.safe_dump(params, sort_keys=False, default_flow_style=None)
    )
    notes = []
    if data.heading_turn:
        notes.append("the GT heading points against the travel: turned by pi")
    if unknown:
        notes.append(f"{unknown} ranges to beacons TL does not list: dropped")
    return counts, notes
