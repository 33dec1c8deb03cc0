"""The wifi_graph_node parameters (declared by the node, read from params files by the tools)."""

from dataclasses import dataclass

from wais_ros.core.config import param


@dataclass
class GraphConfig:
    """How odometry and bearings become the Wi-Fi graph."""

    radio_pose: list = param(
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "x, y, z, roll, pitch, yaw of the radio frame in base_link (metres, radians)",
        float,
    )
    map_frame: str = param("map", "global frame the corrected poses and the AP map are in")
    odom_frame: str = param("odom", "frame of the incoming odometry")
    base_frame: str = param("base_link", "robot body frame")
    odom_topic: str = param("/odom", "topic of the incoming odometry")
    bearing_topic: str = param("/bearing", "topic of the incoming bearings")
    bearing_quality_topic: str = param(
        "/bearing/quality", "topic of the BearingQuality companions of the bearings"
    )
    keyframe_distance: float = param(1.0, "metres travelled that start a new keyframe")
    keyframe_angle: float = param(0.3, "radians turned that start a new keyframe")
    keyframe_interval: float = param(2.0, "seconds after which a new keyframe starts anyway")
    bearing_delay: float = param(
        1.0, "seconds odometry must pass a bearing's stamp before it enters the graph"
    )
    bearing_sigma: float = param(
        0.2, "radians; standard deviation of a bearing that comes without its quality"
    )
    bearing_sigma_min: float = param(
        0.08,
        "radians; no bearing is trusted more than this (neighbouring windows' errors correlate)",
    )
    min_confidence: float = param(
        0.8,
        "bearings with a lower confidence are dropped (below 0.8 a PCAB window has no dominant "
        "path: p90 error 40-80 deg)",
    )
    bearing_gate: float = param(
        0.35, "radians; a bearing this far from the median of its AP's neighbours is an outlier"
    )
    outlier_window: float = param(
        1.0, "seconds either side of a bearing whose bearings of the same AP judge it"
    )
    use_elevation: bool = param(
        True,
        "weigh the elevation a bearing carries (BearingQuality.elevation): with ap_height it "
        "observes the map's scale; false = azimuths only, as the paper",
    )
    elevation_min: float = param(
        0.1,
        "radians; lower elevations are not used (a planar array saturates at the horizon: "
        "there the measured elevation is biased low)",
    )
    huber_k: float = param(1.345, "Huber threshold of the bearing factors, in sigmas")
    use_odom_covariance: bool = param(
        True, "use the growth of the message covariance between keyframes when positive definite"
    )
    odom_sigma_per_m: list = param(
        [0.05, 0.05, 0.01, 0.005, 0.005, 0.03],
        "x, y, z, roll, pitch, yaw odometry std per metre travelled (m/m, rad/m)",
        float,
    )
    odom_sigma_floor: list = param(
        [0.01, 0.01, 0.005, 0.002, 0.002, 0.005],
        "x, y, z, roll, pitch, yaw odometry std of every keyframe step (m, rad)",
        float,
    )
    odom_yaw_sigma_per_rad: float = param(0.02, "odometry yaw std per radian turned")
    tilt_sigma: float = param(
        0.02, "radians; std of each keyframe's roll and pitch about the odometry's (gravity)"
    )
    initial_pose_sigma: list = param(
        [0.01, 0.01, 0.01, 0.01, 0.01, 0.01],
        "x, y, z, roll, pitch, yaw std of the first keyframe in map (m, rad)",
        float,
    )
    ap_height: float = param(
        2.0,
        "metres the APs hang above the radio: the height prior (azimuths cannot observe it; "
        "elevations measure it against the map's scale)",
    )
    ap_height_sigma: float = param(0.3, "metres; std of the AP height prior")
    ap_min_bearings: int = param(8, "bearings an unknown AP needs before triangulation")
    ap_min_spread: float = param(0.5, "radians the triangulating rays must span, seen from the AP")
    ap_inlier_angle: float = param(0.35, "radians; triangulation inlier threshold")
    ap_fallback_bearings: int = param(
        120, "bearings after which an AP that cannot be triangulated starts at the RSSI peak"
    )
    ap_prior_sigma: float = param(
        2.0, "metres; std of the weak prior of an AP started at the RSSI peak"
    )
    ap_reinit_residual: float = param(
        0.8, "radians; an AP whose recent bearings miss it by more than this is re-initialised"
    )
    ap_reinit_window: int = param(25, "recent bearings the re-initialisation test looks at")
    optimizer: str = param("gauss_newton", "iSAM2 step: gauss_newton or dogleg")
    relinearize_threshold: float = param(
        0.1, "iSAM2 relinearisation threshold of the keyframe poses (tangent-space norm)"
    )
    ap_relinearize_threshold: float = param(
        0.25, "metres; iSAM2 relinearisation threshold of the AP positions"
    )
    relinearize_skip: int = param(1, "iSAM2 checks relinearisation every this many updates")
    fixed_lag: float = param(
        180.0, "seconds of keyframes the smoother keeps (APs always stay); 0 = the whole graph"
    )
    batch_history: bool = param(
        False,
        "with a fixed lag: keep every factor of the run for the batch optimum (wais run turns it "
        "on); off, the graph forgets what has left its window and a live node's memory stays flat",
    )
    ap_map_file: str = param(
        "", "YAML AP map loaded at start (if it exists) and written on shutdown; empty = none"
    )
    ap_map_prior_scale: float = param(
        4.0, "loaded APs get a prior of their saved covariance times this"
    )
