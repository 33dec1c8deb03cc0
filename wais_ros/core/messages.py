"""Measurements <-> ROS messages: the one implementation, for rclpy and rosbags messages alike.

Reading works on any message with the right field names (rclpy's, rosbags' deserialised ones).
Writing goes through a :class:`MessageKit`, which knows how its library builds a message and its
arrays: ``wais_ros.core.ros.kit`` for rclpy, ``wais_ros.core.bags.kit`` for rosbags.
"""

from typing import Any, Protocol

import numpy as np

from wais_ros.core.measurements import (
    AccessPointEstimate,
    BearingMeasurement,
    BearingQuality,
    CsiFrame,
    OdometrySample,
    TransformSample,
)
from wais_ros.core.time import ns_to_sec_nanosec, stamp_to_ns


class MessageKit(Protocol):
    """How one message library builds messages and their array fields."""

    def new(self, msgtype: str, **fields: Any) -> Any:
        """A message of ``msgtype`` (``pkg/msg/Name``) with every field given."""

    def u8(self, data: bytes) -> Any:
        """A ``uint8[]`` field."""

    def i32(self, values: Any) -> Any:
        """An ``int32[]`` field."""

    def f64(self, values: Any) -> Any:
        """A ``float64[]`` field."""

    def f64_fixed(self, values: Any) -> Any:
        """A ``float64[N]`` field."""


# ----------------------------------------------------------------------------- common pieces


def header(kit: MessageKit, stamp_ns: int, frame_id: str) -> Any:
    sec, nanosec = ns_to_sec_nanosec(stamp_ns)
    stamp = kit.new("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)
    return kit.new("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)


def _point(kit: MessageKit, xyz: np.ndarray) -> Any:
    return kit.new("geometry_msgs/msg/Point", x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def _vector3(kit: MessageKit, xyz: np.ndarray) -> Any:
    x, y, z = (float(v) for v in xyz)
    return kit.new("geometry_msgs/msg/Vector3", x=x, y=y, z=z)


def _quaternion(kit: MessageKit, q: np.ndarray) -> Any:
    x, y, z, w = (float(v) for v in q)
    return kit.new("geometry_msgs/msg/Quaternion", x=x, y=y, z=z, w=w)


def _pose(kit: MessageKit, position: np.ndarray, orientation: np.ndarray) -> Any:
    return kit.new(
        "geometry_msgs/msg/Pose",
        position=_point(kit, position),
        orientation=_quaternion(kit, orientation),
    )


def _xyz(msg: Any) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z], dtype=np.float64)


def _xyzw(msg: Any) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z, msg.w], dtype=np.float64)


def _bytes(field: Any) -> bytes:
    return bytes(bytearray(np.asarray(field, dtype=np.uint8).tobytes()))


# ----------------------------------------------------------------------------- rf_msgs/Wifi


def csi_from_wifi(msg: Any) -> np.ndarray:
    """The CSI of a ``Wifi`` as complex ``(n_sub, n_rows, n_cols)``, from its own sizes.

    ValueError when the arrays disagree with ``n_sub * n_rows * n_cols``.
    """
    shape = (int(msg.n_sub), int(msg.n_rows), int(msg.n_cols))
    real = np.asarray(msg.csi_real, dtype=np.float64)
    imag = np.asarray(msg.csi_imag, dtype=np.float64)
    expected = shape[0] * shape[1] * shape[2]
    if real.size != expected or imag.size != expected:
        raise ValueError(
            f"csi_real/csi_imag hold {real.size}/{imag.size} values, "
            f"n_sub*n_rows*n_cols = {expected}"
        )
    return (real + 1j * imag).reshape(shape, order="F")


def frame_from_wifi(msg: Any) -> CsiFrame:
    """A :class:`CsiFrame` from a ``Wifi`` message (ValueError on inconsistent sizes)."""
    return CsiFrame(
        stamp_ns=stamp_to_ns(msg.header.stamp),
        txmac=_bytes(msg.txmac),
        chan=int(msg.chan),
        bw=int(msg.bw),
        csi=csi_from_wifi(msg),
        rssi=int(msg.rssi),
        seq=int(msg.seq_num),
        ap_id=int(msg.ap_id),
        mcs=int(msg.mcs),
        fc=int(msg.fc),
        rx_id=str(msg.rx_id),
        msg_id=int(msg.msg_id),
        frame_id=str(msg.header.frame_id),
    )


def wifi_from_frame(kit: MessageKit, frame: CsiFrame) -> Any:
    """A ``Wifi`` message in the WiROS layout (Fortran order of ``(n_sub, n_rows, n_cols)``)."""
    n_sub, n_rows, n_cols = frame.csi.shape
    flat = frame.csi.reshape(-1, order="F")
    return kit.new(
        "rf_msgs/msg/Wifi",
        header=header(kit, frame.stamp_ns, frame.frame_id),
        ap_id=frame.ap_id,
        txmac=kit.u8(frame.txmac),
        chan=frame.chan,
        n_sub=n_sub,
        n_rows=n_rows,
        n_cols=n_cols,
        bw=frame.bw,
        mcs=frame.mcs,
        rssi=frame.rssi,
        fc=frame.fc,
        seq_num=frame.seq,
        csi_real=kit.f64(np.ascontiguousarray(flat.real)),
        csi_imag=kit.f64(np.ascontiguousarray(flat.imag)),
        rx_id=frame.rx_id,
        msg_id=frame.msg_id,
    )


# ----------------------------------------------------------------------------- bearings


def bearing_msg(kit: MessageKit, b: BearingMeasurement) -> Any:
    """A WiROS ``Bearing``: ``aoa[0]`` is the direct path."""
    return kit.new(
        "rf_msgs/msg/Bearing",
        header=header(kit, b.stamp_ns, b.frame_id),
        ap_id=b.ap_id,
        txmac=kit.u8(b.txmac),
        n_tx=b.n_tx,
        n_rx=b.n_rx,
        seq=b.seq,
        rssi=kit.i32(np.asarray(b.rssi, dtype=np.int32)),
        aoa=kit.f64(np.array([b.aoa], dtype=np.float64)),
    )


def bearing_quality_msg(kit: MessageKit, b: BearingMeasurement) -> Any:
    """The ``BearingQuality`` companion of :func:`bearing_msg` (same header and txmac)."""
    return kit.new(
        "rf_msgs/msg/BearingQuality",
        header=header(kit, b.stamp_ns, b.frame_id),
        txmac=kit.u8(b.txmac),
        confidence=float(b.confidence),
        sigma=float(b.sigma),
        n_packets=int(b.n_packets),
        calibrated=bool(b.calibrated),
        elevation=float(b.elevation),
        elevation_sigma=float(b.elevation_sigma),
    )


def bearing_from_msg(msg: Any, quality: Any | None = None) -> BearingMeasurement:
    """A :class:`BearingMeasurement` from a ``Bearing`` (and its ``BearingQuality`` if known).

    ValueError when ``aoa`` is empty.
    """
    aoa = np.asarray(msg.aoa, dtype=np.float64)
    if aoa.size == 0:
        raise ValueError("Bearing has no aoa")
    b = BearingMeasurement(
        stamp_ns=stamp_to_ns(msg.header.stamp),
        txmac=_bytes(msg.txmac),
        aoa=float(aoa[0]),
        rssi=[int(v) for v in np.asarray(msg.rssi)],
        ap_id=int(msg.ap_id),
        seq=int(msg.seq),
        n_rx=int(msg.n_rx),
        n_tx=int(msg.n_tx),
        frame_id=str(msg.header.frame_id),
    )
    return b if quality is None else quality_from_msg(quality).apply_to(b)


def quality_from_msg(msg: Any) -> BearingQuality:
    """The fields of a ``BearingQuality`` message."""
    return BearingQuality(
        confidence=float(msg.confidence),
        sigma=float(msg.sigma),
        n_packets=int(msg.n_packets),
        calibrated=bool(msg.calibrated),
        elevation=float(msg.elevation),
        elevation_sigma=float(msg.elevation_sigma),
    )


# ----------------------------------------------------------------------------- odometry


def odometry_msg(kit: MessageKit, o: OdometrySample) -> Any:
    """A ``nav_msgs/Odometry``."""
    pose = kit.new(
        "geometry_msgs/msg/PoseWithCovariance",
        pose=_pose(kit, o.position, o.orientation),
        covariance=kit.f64_fixed(np.asarray(o.covariance, dtype=np.float64).reshape(36)),
    )
    twist = kit.new(
        "geometry_msgs/msg/TwistWithCovariance",
        twist=kit.new(
            "geometry_msgs/msg/Twist",
            linear=_vector3(kit, o.linear_velocity),
            angular=_vector3(kit, o.angular_velocity),
        ),
        covariance=kit.f64_fixed(np.zeros(36)),
    )
    return kit.new(
        "nav_msgs/msg/Odometry",
        header=header(kit, o.stamp_ns, o.frame_id),
        child_frame_id=o.child_frame_id,
        pose=pose,
        twist=twist,
    )


def odometry_from_msg(msg: Any) -> OdometrySample:
    """An :class:`OdometrySample` from a ``nav_msgs/Odometry``."""
    return OdometrySample(
        stamp_ns=stamp_to_ns(msg.header.stamp),
        position=_xyz(msg.pose.pose.position),
        orientation=_xyzw(msg.pose.pose.orientation),
        covariance=np.asarray(msg.pose.covariance, dtype=np.float64).reshape(6, 6),
        frame_id=str(msg.header.frame_id),
        child_frame_id=str(msg.child_frame_id),
        linear_velocity=_xyz(msg.twist.twist.linear),
        angular_velocity=_xyz(msg.twist.twist.angular),
    )


def path_msg(kit: MessageKit, stamp_ns: int, frame_id: str, poses: list[OdometrySample]) -> Any:
    """A ``nav_msgs/Path`` of the given poses (each stamped with its own time)."""
    stamped = [
        kit.new(
            "geometry_msgs/msg/PoseStamped",
            header=header(kit, p.stamp_ns, frame_id),
            pose=_pose(kit, p.position, p.orientation),
        )
        for p in poses
    ]
    return kit.new("nav_msgs/msg/Path", header=header(kit, stamp_ns, frame_id), poses=stamped)


def poses_from_path(msg: Any) -> list[OdometrySample]:
    """The poses of a ``nav_msgs/Path`` in its frame."""
    return [
        OdometrySample(
            stamp_ns=stamp_to_ns(p.header.stamp),
            position=_xyz(p.pose.position),
            orientation=_xyzw(p.pose.orientation),
            frame_id=str(msg.header.frame_id),
        )
        for p in msg.poses
    ]


def tf_msg(kit: MessageKit, transforms: list[TransformSample]) -> Any:
    """A ``tf2_msgs/TFMessage``."""
    return kit.new(
        "tf2_msgs/msg/TFMessage",
        transforms=[
            kit.new(
                "geometry_msgs/msg/TransformStamped",
                header=header(kit, t.stamp_ns, t.frame_id),
                child_frame_id=t.child_frame_id,
                transform=kit.new(
                    "geometry_msgs/msg/Transform",
                    translation=_vector3(kit, t.translation),
                    rotation=_quaternion(kit, t.rotation),
                ),
            )
            for t in transforms
        ],
    )


def transforms_from_tf(msg: Any) -> list[TransformSample]:
    """The transforms of a ``tf2_msgs/TFMessage``."""
    return [
        TransformSample(
            stamp_ns=stamp_to_ns(t.header.stamp),
            frame_id=str(t.header.frame_id),
            child_frame_id=str(t.child_frame_id),
            translation=_xyz(t.transform.translation),
            rotation=_xyzw(t.transform.rotation),
        )
        for t in msg.transforms
    ]


# ----------------------------------------------------------------------------- AP map


def ap_map_msg(
    kit: MessageKit, stamp_ns: int, frame_id: str, aps: list[AccessPointEstimate]
) -> Any:
    """An ``rf_msgs/AccessPointMap``."""
    return kit.new(
        "rf_msgs/msg/AccessPointMap",
        header=header(kit, stamp_ns, frame_id),
        aps=[
            kit.new(
                "rf_msgs/msg/AccessPointEstimate",
                txmac=kit.u8(ap.txmac),
                position=_point(kit, ap.position),
                covariance=kit.f64_fixed(np.asarray(ap.covariance, dtype=np.float64).reshape(9)),
                n_bearings=int(ap.n_bearings),
            )
            for ap in aps
        ],
    )


def aps_from_map(msg: Any) -> list[AccessPointEstimate]:
    """The APs of an ``rf_msgs/AccessPointMap``."""
    return [
        AccessPointEstimate(
            txmac=_bytes(ap.txmac),
            position=_xyz(ap.position),
            covariance=np.asarray(ap.covariance, dtype=np.float64).reshape(3, 3),
            n_bearings=int(ap.n_bearings),
        )
        for ap in msg.aps
    ]
