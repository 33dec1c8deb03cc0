"""The measurements that flow between the rooms, as plain dataclasses (no ROS types).

Algorithms take and return these; ``wais_ros.core.messages`` converts them to and from ROS messages
(rclpy's or rosbags', which share field names). Stamps are integer nanoseconds; angles radians;
positions metres; quaternions ``(x, y, z, w)``.
"""

from dataclasses import dataclass, field

import numpy as np


def mac_to_str(mac: bytes) -> str:
    """``aa:bb:cc:dd:ee:ff``."""
    return ":".join(f"{b:02x}" for b in mac)


def mac_from_str(text: str) -> bytes:
    """The 6 bytes of ``aa:bb:cc:dd:ee:ff`` (or ``-`` separated); ValueError if malformed."""
    parts = text.replace("-", ":").split(":")
    if len(parts) != 6:
        raise ValueError(f"not a MAC address: {text!r}")
    return bytes(int(p, 16) for p in parts)


@dataclass
class CsiFrame:
    """One received frame: CSI of every (rx, tx) pair on the raw, fft-shifted FFT bins."""

    stamp_ns: int
    txmac: bytes
    chan: int
    bw: int
    #: complex128 ``(n_sub, n_rx, n_tx)``, fft-shifted raw bins, zeros on unused bins/streams
    csi: np.ndarray
    rssi: int
    seq: int = 0
    ap_id: int = 0
    mcs: int = 0
    fc: int = 0
    rx_id: str = ""
    msg_id: int = 0
    frame_id: str = ""


@dataclass
class BearingMeasurement:
    """The direct-path bearing of one AP from a window of its frames."""

    stamp_ns: int
    txmac: bytes
    #: direct-path bearing in the radio frame, counter-clockwise from +x, in (-pi, pi]
    aoa: float
    rssi: list[int] = field(default_factory=list)
    ap_id: int = 0
    seq: int = 0
    n_rx: int = 4
    n_tx: int = 1
    frame_id: str = ""
    #: how clearly one path dominated the window (PCAB: largest eigenvalue share), in (0, 1]
    confidence: float = 1.0
    #: suggested standard deviation of ``aoa``, radians
    sigma: float = 0.1
    n_packets: int = 0
    calibrated: bool = True
    #: elevation above the radio's x-y plane, radians in [0, pi/2]; NaN when not measured
    elevation: float = float("nan")
    #: suggested standard deviation of ``elevation``, radians
    elevation_sigma: float = float("nan")


#: elevations below this count as this one in :func:`elevation_tangent` (radians; at the horizon
#: an elevation says nothing)
ELEVATION_FLOOR = np.radians(1.0)


def elevation_tangent(elevation: float) -> float:
    """``tan(elevation)``, floored: an elevation's std is inversely proportional to it (a planar
    array's phases move as ``cos(elevation)``: processing_node.pcab). So is
    ``BearingQuality.elevation_sigma``, which a consumer may re-evaluate at another elevation."""
    return float(np.tan(max(elevation, ELEVATION_FLOOR)))


@dataclass
class BearingQuality:
    """What a ``BearingQuality`` message adds to its bearing (the fields of the same names)."""

    confidence: float
    sigma: float
    n_packets: int
    calibrated: bool
    elevation: float = float("nan")
    elevation_sigma: float = float("nan")

    def apply_to(self, b: BearingMeasurement) -> BearingMeasurement:
        """``b`` with these fields set (in place)."""
        b.confidence, b.sigma = self.confidence, self.sigma
        b.n_packets, b.calibrated = self.n_packets, self.calibrated
        b.elevation, b.elevation_sigma = self.elevation, self.elevation_sigma
        return b


@dataclass
class OdometrySample:
    """A pose of ``child_frame_id`` in ``frame_id`` (nav_msgs/Odometry without the ROS)."""

    stamp_ns: int
    position: np.ndarray
    orientation: np.ndarray
    #: 6x6 pose covariance (x, y, z, rot x, rot y, rot z), as nav_msgs/Odometry
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))
    frame_id: str = "odom"
    child_frame_id: str = "base_link"
    linear_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class AccessPointEstimate:
    """Where one AP is, how sure we are, and from how many bearings."""

    txmac: bytes
    position: np.ndarray
    covariance: np.ndarray = field(default_factory=lambda: np.eye(3))
    n_bearings: int = 0


@dataclass
class TransformSample:
    """A transform ``frame_id`` -> ``child_frame_id`` at a stamp (one TransformStamped)."""

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    translation: np.ndarray
    rotation: np.ndarray
