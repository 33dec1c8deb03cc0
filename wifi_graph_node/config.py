"""The wifi_graph_node parameters (declared by the node, read from params files by the tools)."""

from dataclasses import dataclass

import numpy as np

from wais_ros.core import topics
from wais_ros.core.config import param
from wais_ros.core.counters import ReportingConfig
from wais_ros.core.errors import ConfigError


@dataclass
class GraphConfig(ReportingConfig):
    """How odometry and bearings become the Wi-Fi graph."""

    radio_pose: list[float] = param(
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "x, y, z, roll, pitch, yaw of the radio frame in base_link (metres, radians)",
        float,
    )
    map_frame: str = param("map", "global frame the corrected poses and the AP map are in")
    odom_frame: str = param("odom", "frame of the incoming odometry")
    base_frame: str = param("base_link", "robot body frame")
    odom_topic: str = param(topics.ODOM, "topic of the incoming odometry")
    bearing_topic: str = param(topics.BEARING, "topic of the incoming bearings")
    bearing_quality_topic: str = param(
        topics.BEARING_QUALITY, "topic of the BearingQuality companions of the bearings"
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
    odom_sigma_per_m: list[float] = param(
        [0.05, 0.05, 0.01, 0.005, 0.005, 0.03],
        "x, y, z, roll, pitch, yaw odometry std per metre travelled (m/m, rad/m)",
        float,
    )
    odom_sigma_floor: list[float] = param(
        [0.01, 0.01, 0.005, 0.002, 0.002, 0.005],
        "x, y, z, roll, pitch, yaw odometry std of every keyframe step (m, rad)",
        float,
    )
    odom_yaw_sigma_per_rad: float = param(0.02, "odometry yaw std per radian turned")
    tilt_sigma: float = param(
        0.02, "radians; std of each keyframe's roll and pitch about the odometry's (gravity)"
    )
    initial_pose_sigma: list[float] = param(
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
        4.0,
        "loaded APs get a prior of their saved covariance times this (a height the map did not "
        "observe: ap_height_sigma's)",
    )
    odom_scale_window: float = param(
        0.0,
        "seconds of keyframes an odometry scale error is fitted over (from the estimate the "
        "elevations and ranges shape) and taken out of the next steps; 0 = none",
    )
    ap_side_arrays: list[str] = param(
        [],
        "arrays at APs that measure the robot's bearing (its header.frame_id names the array), as "
        "'FRAME=known|erroneous,x,y,z,yaw' in map or 'FRAME=unknown,z,yaw'",
        str,
    )
    ap_side_position_sigma: float = param(
        1.0, "metres; horizontal std of the given position of an erroneous AP-side array"
    )
    use_uwb: bool = param(
        True, "fuse UWB ranges (uwb_range_topic) beside the bearings; nothing changes without any"
    )
    uwb_range_topic: str = param(topics.UWB_RANGE, "topic of the incoming UWB ranges")
    anchors: list[str] = param(
        [],
        "surveyed UWB anchors as 'ID=x,y,z' (map frame, metres); others are mapped as landmarks",
        str,
    )
    tag_pose: list[float] = param(
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "x, y, z, roll, pitch, yaw of the UWB tag's antenna in base_link (metres, radians)",
        float,
    )
    uwb_range_sigma: float = param(
        0.1, "metres; no range is trusted more than this (nor one that comes without its std)"
    )
    uwb_huber_k: float = param(1.345, "Huber threshold of the range factors, in sigmas")
    uwb_gate: float = param(
        2.0, "metres; a range this far from its settled anchor's estimate is an outlier (NLOS)"
    )
    uwb_bias: str = param(
        "common",
        "range bias state: common (one for every link), per_anchor (one per link) or none",
    )
    uwb_bias_initial: float = param(0.0, "metres; the range bias the estimate starts from")
    uwb_bias_sigma: float = param(5.0, "metres; std of the prior of the range bias")
    uwb_bias_walk: float = param(
        0.005, "metres per sqrt(second); random walk of the range bias between keyframes"
    )
    uwb_bias_period: float = param(
        5.0,
        "seconds one bias (and scale) variable serves the ranges before the next continues its "
        "random walk",
    )
    uwb_range_scale: bool = param(
        False,
        "estimate a range scale error beside the bias (a fast ranging clock reads every range "
        "some percent long; Plaza's 7%) once the fused ranges spread 3 m (std), against the "
        "surveyed anchors or, with mapped ones, the odometry's length; needs uwb_bias common "
        "or per_anchor",
    )
    uwb_scale_sigma: float = param(0.1, "std of the prior of the range scale error (0.1 = 10%)")
    uwb_scale_walk: float = param(
        1e-4, "per sqrt(second); random walk of the range scale error between keyframes"
    )
    uwb_anchor_sigma: float = param(0.02, "metres; std of a surveyed anchor's position")
    uwb_anchor_height: float = param(
        0.0, "metres an unknown anchor stands above the tag (ranges from a plane cannot see it)"
    )
    uwb_anchor_height_sigma: float = param(1.0, "metres; std of the unknown anchors' height prior")
    uwb_anchor_min_ranges: int = param(
        40, "ranges an unknown anchor needs before it is multilaterated"
    )
    uwb_anchor_min_spread: float = param(
        3.0, "metres the tag positions of those ranges must span in every direction"
    )
    uwb_reinit_residual: float = param(
        1.0, "metres; an unknown anchor whose recent ranges miss it by more is re-multilaterated"
    )
    uwb_reinit_window: int = param(40, "recent ranges the re-multilateration test looks at")
    use_uwb_walls: bool = param(
        False,
        "map walls from the ranges' reflections in the graph (virtual transmitters: the wall, "
        "the anchor and the pose in one factor per reflection) and publish them on uwb/walls; "
        "needs use_uwb",
    )
    uwb_wall_sigma: float = param(0.05, "metres; std of a reflection's excess (its TDoA x c)")
    uwb_wall_gate: float = param(
        0.15, "metres; a reflection is a wall's when the wall predicts its excess this closely"
    )
    uwb_wall_min_support: int = param(
        40, "reflections no wall explains that must agree on a new wall before it starts"
    )
    range_only_walk: float = param(
        0.5,
        "metres per sqrt(second); without odometry (range_only, or wais run on ranges alone), "
        "the random walk that stands in for it between keyframes",
    )
    range_only: bool = param(
        False,
        "no odometry: odom_topic is not read and each UWB range gets a stand-in odometry message "
        "at its stamp (range_only_walk), as wais run does for a recording of ranges alone; "
        "needs use_uwb",
    )
    path_max_poses: int = param(
        2000,
        "newest keyframes wais/path carries (0 = every keyframe since the start; wais run "
        "writes them all, for wais eval)",
    )


def validate(config: GraphConfig) -> None:
    """ConfigError naming the first parameter out of its range (before anything is built)."""
    positive = [
        "keyframe_distance",
        "keyframe_angle",
        "keyframe_interval",
        "bearing_sigma",
        "bearing_sigma_min",
        "huber_k",
        "tilt_sigma",
        "bearing_gate",
        "outlier_window",
        "ap_height_sigma",
        "ap_min_spread",
        "ap_inlier_angle",
        "ap_prior_sigma",
        "ap_reinit_residual",
        "relinearize_threshold",
        "ap_relinearize_threshold",
        "ap_map_prior_scale",
        "ap_side_position_sigma",
        "uwb_range_sigma",
        "uwb_huber_k",
        "uwb_gate",
        "uwb_bias_sigma",
        "uwb_bias_walk",
        "uwb_scale_sigma",
        "uwb_scale_walk",
        "uwb_anchor_sigma",
        "uwb_anchor_height_sigma",
        "uwb_anchor_min_spread",
        "uwb_reinit_residual",
        "range_only_walk",
        "uwb_wall_sigma",
        "uwb_wall_gate",
    ]
    for name in positive:
        value = getattr(config, name)
        if not np.isfinite(value) or value <= 0:
            raise ConfigError(f"parameter '{name}' must be a positive number, got {value!r}")
    if config.bearing_delay < 0:
        raise ConfigError("parameter 'bearing_delay' must be >= 0")
    if not 0.0 <= config.min_confidence <= 1.0:  # processing_node's range: the same values
        raise ConfigError(
            f"parameter 'min_confidence' must lie in [0, 1], got {config.min_confidence!r}"
        )
    if config.uwb_bias not in ("common", "per_anchor", "none"):
        raise ConfigError(
            f"parameter 'uwb_bias' must be common, per_anchor or none, got {config.uwb_bias!r}"
        )
    if config.uwb_bias_period < 0 or 0 < config.fixed_lag < 4 * config.uwb_bias_period:
        raise ConfigError("parameter 'uwb_bias_period' must be >= 0 and at most fixed_lag / 4")
    if config.use_uwb_walls and not config.use_uwb:
        raise ConfigError("parameter 'use_uwb_walls' needs 'use_uwb' (the ranges' anchors)")
    if config.uwb_range_scale and config.uwb_bias == "none":
        raise ConfigError("parameter 'uwb_range_scale' needs 'uwb_bias' common or per_anchor")
    for name in (
        "ap_min_bearings",
        "ap_fallback_bearings",
        "ap_reinit_window",
        "uwb_anchor_min_ranges",
        "uwb_reinit_window",
        "uwb_wall_min_support",
    ):
        if getattr(config, name) < 2:
            raise ConfigError(f"parameter '{name}' must be >= 2")
    if config.relinearize_skip < 1:
        raise ConfigError("parameter 'relinearize_skip' must be >= 1")
    for name in ("odom_sigma_per_m", "odom_sigma_floor", "initial_pose_sigma"):
        values = np.asarray(getattr(config, name), dtype=np.float64)
        if values.shape != (6,) or not np.all(np.isfinite(values)) or np.any(values < 0):
            raise ConfigError(f"parameter '{name}' must list 6 non-negative numbers")
    if np.any(np.asarray(config.odom_sigma_floor) <= 0) or np.any(
        np.asarray(config.initial_pose_sigma) <= 0
    ):
        raise ConfigError("parameters 'odom_sigma_floor' and 'initial_pose_sigma' must be > 0")
    if config.odom_scale_window < 0:
        raise ConfigError("parameter 'odom_scale_window' must be >= 0 (0 = no scale state)")
    if config.fixed_lag < 0:
        raise ConfigError("parameter 'fixed_lag' must be >= 0 (0 = the whole graph)")
    if config.path_max_poses < 0:
        raise ConfigError("parameter 'path_max_poses' must be >= 0 (0 = every keyframe)")
    if config.range_only and not config.use_uwb:
        raise ConfigError("parameter 'range_only' needs 'use_uwb' (the ranges place the robot)")
    if 0 < config.fixed_lag < 2 * (config.bearing_delay + config.keyframe_interval):
        raise ConfigError(
            "parameter 'fixed_lag' must be at least 2 * (bearing_delay + keyframe_interval)"
        )
