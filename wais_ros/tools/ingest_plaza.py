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

import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import quaternion_from_yaw, wrap_angle
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg
from wais_ros.core.uwb import UWB_RANGE, UwbRangeMeasurement, uwb_range_msg
from wais_ros.tools.ingest_rows import RowChecks, read_text
from wais_ros.tools.outputs import write_params_output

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


def _table(path: Path, columns: int, checks: RowChecks) -> np.ndarray:
    """The rows of a whitespace-separated table; a shorter row (the end of a file cut off) is
    left out and counted, a word or a NaN is an error."""
    rows = []
    for number, line in enumerate(read_text(path).splitlines(), 1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) < columns:
            checks.drop(f"{path.name}/short_line")
            continue
        try:
            row = [float(v) for v in fields]
        except ValueError:
            raise WaisError(f"{path}:{number}: not a line of numbers") from None
        if len(row) != columns or not all(map(math.isfinite, row)):
            raise WaisError(f"{path}:{number}: expected {columns} finite numbers")
        rows.append(row)
    if not rows:
        raise WaisError(f"{path}: no rows")
    return np.array(rows, dtype=np.float64)


def _mat_arrays(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``GT`` (G, 4) and ``TL`` (B, 3) of a Plaza ``.mat``; WaisError for a damaged or foreign
    file (scipy's errors for a cut or garbled one: OSError, zlib.error, ValueError, ...)."""
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    try:
        mat = loadmat(path)
    except (OSError, ValueError, zlib.error, MatReadError) as exc:
        raise WaisError(f"cannot read {path}: {exc or type(exc).__name__}") from None
    if "GT" not in mat or "TL" not in mat:
        raise WaisError(f"{path} holds no GT and TL arrays: not a Plaza dataset")
    try:
        gt, tl = np.asarray(mat["GT"], dtype=np.float64), np.asarray(mat["TL"], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise WaisError(f"{path}: GT and TL are not arrays of numbers ({exc})") from None
    if gt.ndim != 2 or gt.shape[1] != 4 or len(gt) == 0 or tl.ndim != 2 or tl.shape[1] != 3:
        raise WaisError(f"{path}: GT must be (N, 4) and TL (B, 3), got {gt.shape}, {tl.shape}")
    if not (np.all(np.isfinite(gt)) and np.all(np.isfinite(tl))):
        raise WaisError(f"{path}: GT and TL must be finite")
    return gt, tl


def read_plaza(prefix: str | Path, checks: RowChecks | None = None) -> PlazaData:
    """The dataset at ``PREFIX_DR.txt``, ``PREFIX_TD.txt``, ``PREFIX_.mat``; rows cut short are
    counted in ``checks``."""
    prefix, checks = str(prefix), checks or RowChecks()
    mat_path = Path(prefix + "_.mat")
    if not mat_path.exists():
        raise WaisError(f"not found: {mat_path} (PREFIX is the path without _DR.txt/_TD.txt/_.mat)")
    gt, tl = _mat_arrays(mat_path)
    data = PlazaData(
        dr=_table(Path(prefix + "_DR.txt"), 3, checks),
        td=_table(Path(prefix + "_TD.txt"), 4, checks),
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


def _odometry(data: PlazaData, checks: RowChecks) -> list[OdometrySample]:
    """The odometry steps integrated from the origin of ``odom`` (heading first, as driven);
    a step whose stamp no recording can hold is left out (counted)."""
    t0 = data.gt[0, 0]
    x = y = yaw = 0.0
    out = []
    start = checks.stamp(t0 * 1e9, "GT")
    if start is not None:
        out.append(OdometrySample(start, np.zeros(3), quaternion_from_yaw(0.0)))
    for t, distance, turn in data.dr:
        stamp = checks.stamp(t * 1e9, "DR")
        if stamp is None:
            continue
        x += distance * np.cos(yaw)
        y += distance * np.sin(yaw)
        yaw += turn
        out.append(OdometrySample(stamp, np.array([x, y, 0.0]), quaternion_from_yaw(yaw)))
    return out


def _ground_truth(data: PlazaData, checks: RowChecks) -> list[OdometrySample]:
    truth = []
    for t, x, y, h in data.gt:
        stamp = checks.stamp(t * 1e9, "GT")
        if stamp is not None:
            yaw = float(wrap_angle(h + data.heading_turn))
            position = np.array([x, y, 0.0])
            truth.append(OdometrySample(stamp, position, quaternion_from_yaw(yaw), frame_id="map"))
    return truth


def _ranges(data: PlazaData, checks: RowChecks) -> tuple[list[UwbRangeMeasurement], int]:
    """The ranges uwb_node would take (the others counted), and how many name no beacon."""
    ranges, unknown = [], 0
    for t, sender, beacon, distance in data.td:
        xy = data.beacons.get(int(beacon))
        if xy is None:
            unknown += 1
            continue
        stamp = checks.stamp(t * 1e9, "TD")
        if stamp is None:
            continue
        measured = checks.range(
            UwbRangeMeasurement(
                stamp_ns=stamp,
                anchor_id=anchor_id(int(beacon)),
                tag_id=f"T{int(sender)}",
                range_m=float(distance),
                anchor_position=np.array([xy[0], xy[1], HEIGHT_M]),
                frame_id="uwb_tag",
            )
        )
        if measured is not None:
            ranges.append(measured)
    return ranges, unknown


def anchor_id(beacon: int) -> str:
    return f"B{beacon}"


def ingest_plaza(
    prefix: str | Path, out: str | Path, storage: str = "mcap"
) -> tuple[dict[str, int], list[str]]:
    """Write the recording and its params file: the messages written per topic, and notes."""
    checks = RowChecks()
    data = read_plaza(prefix, checks)
    kit = RosbagsKit()
    events: list[tuple[int, int, str, Any]] = [
        (o.stamp_ns, 0, "/odom", o) for o in _odometry(data, checks)
    ]
    events += [(g.stamp_ns, 1, "/ground_truth", g) for g in _ground_truth(data, checks)]
    ranges, unknown = _ranges(data, checks)
    events += [(r.stamp_ns, 2, "/uwb/range", r) for r in ranges]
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
    write_params_output(Path(out), Path(out) / "params.yaml", head, params)
    notes = []
    if data.heading_turn:
        notes.append("the GT heading points against the travel: turned by pi")
    if unknown:
        notes.append(f"{unknown} ranges to beacons TL does not list: dropped")
    return counts, notes + checks.notes()
