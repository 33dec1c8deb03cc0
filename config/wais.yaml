# Default parameters of the three wais-ros nodes (ROS 2 --params-file format).
# The same file works with `csi_node --ros-args --params-file config/wais.yaml` and with
# `wais run BAG --params config/wais.yaml`. Every parameter is listed at its default.
csi_node:
  ros__parameters:
    # seconds between two summary lines of the node's counters in the log; 0 = never
    summary_period: 30.0
    # CSI source: 'udp' (Nexmon UDP stream), 'pcap' or 'bag'
    source: "udp"
    # udp: address to bind the Nexmon CSI socket to
    bind_address: "0.0.0.0"
    # udp: UDP port Nexmon sends CSI to
    port: 5500
    # pcap/bag: the capture file or recording to replay
    path: ""
    # pcap/bag: replay speed relative to the recorded time; 0 = fast
    rate: 1.0
    # pcap/bag: start again at the end
    loop: false
    # radio chip: bcm4366c0, bcm43455c0, bcm4358 or bcm4339
    chip: "bcm4366c0"
    # radio name written to Wifi.rx_id (compensation file prefix)
    rx_id: "wais"
    # frame of the radio, written to Wifi.header.frame_id
    frame_id: "wifi_radio"
    # only frames from these transmitter MACs (empty = all)
    mac_allowlist: []
    # only frames on these centre channels (empty = all)
    channels: []
    # seconds to wait for the rest of a frame's packets
    frame_timeout: 0.05
    # transmitters whose state is kept; the least recently heard beyond is forgotten
    max_transmitters: 4096
    # topic the frames are published on
    topic: "csi"
processing_node:
  ros__parameters:
    # seconds between two summary lines of the node's counters in the log; 0 = never
    summary_period: 30.0
    # antenna positions x0,y0,x1,y1,... in metres, radio frame
    rx_position: [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]
    # CSI rows (receive cores) that are the antennas of rx_position, in its order (e.g. [1, 0, 3]); empty = rows 0, 1, ... as many as rx_position lists
    rx_chains: []
    # dBm; frames weaker than this are not used
    rssi_threshold: -65.0
    # bearing algorithm: pcab, fft, music, spotfi or ula_tof
    algo: "pcab"
    # folder of WiROS {rx_id}-{chan}.npy phase compensation (relative in a params file: to that file's folder)
    compensation_dir: ""
    # 'bcm4366c0' applies that chip's empirical corrections
    chip_quirks: "none"
    # topic of the incoming CSI
    csi_topic: "csi"
    # topic the bearings are published on
    bearing_topic: "bearing"
    # topic of the BearingQuality companion of each bearing
    quality_topic: "bearing/quality"
    # seconds of an AP's recent CSI per bearing (the paper: 0.5-1)
    window_s: 1.0
    # seconds between two bearings of one AP
    hop_s: 0.5
    # packets a window needs before it gives a bearing
    min_packets: 3
    # at most this many recent packets per window (WiROS: 40)
    max_packets: 40
    # transmitters whose windows are kept; the least recently heard beyond is forgotten
    max_transmitters: 4096
    # lowest bearing searched, degrees (the paper: -160; a ULA uses its half plane)
    search_min_deg: -180.0
    # highest bearing searched, degrees (the paper: 160)
    search_max_deg: 180.0
    # grid step of the coarse bearing search, degrees
    coarse_step_deg: 2.0
    # grid step of the fine search around the best, degrees
    fine_step_deg: 0.05
    # suggested bearing std at confidence 1, degrees
    sigma_min_deg: 3.0
    # suggested bearing std when no path dominates, degrees
    sigma_max_deg: 45.0
    # windows whose confidence (largest eigenvalue share) is below this have no dominant path (typically NLOS) and give no bearing; 0 publishes every window
    min_confidence: 0.8
    # dB below the strongest antenna at which an antenna counts as dead (frame dropped)
    dead_antenna_db: -30.0
wifi_graph_node:
  ros__parameters:
    # seconds between two summary lines of the node's counters in the log; 0 = never
    summary_period: 30.0
    # x, y, z, roll, pitch, yaw of the radio frame in base_link (metres, radians)
    radio_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # global frame the corrected poses and the AP map are in
    map_frame: "map"
    # frame of the incoming odometry
    odom_frame: "odom"
    # robot body frame
    base_frame: "base_link"
    # topic of the incoming odometry
    odom_topic: "odom"
    # topic of the incoming bearings
    bearing_topic: "bearing"
    # topic of the BearingQuality companions of the bearings
    bearing_quality_topic: "bearing/quality"
    # metres travelled that start a new keyframe
    keyframe_distance: 1.0
    # radians turned that start a new keyframe
    keyframe_angle: 0.3
    # seconds after which a new keyframe starts anyway
    keyframe_interval: 2.0
    # seconds odometry must pass a bearing's stamp before it enters the graph
    bearing_delay: 1.0
    # radians; standard deviation of a bearing that comes without its quality
    bearing_sigma: 0.2
    # radians; no bearing is trusted more than this (neighbouring windows' errors correlate)
    bearing_sigma_min: 0.08
    # bearings with a lower confidence are dropped (below 0.8 a PCAB window has no dominant path: p90 error 40-80 deg)
    min_confidence: 0.8
    # radians; a bearing this far from the median of its AP's neighbours is an outlier
    bearing_gate: 0.35
    # seconds either side of a bearing whose bearings of the same AP judge it
    outlier_window: 1.0
    # weigh the elevation a bearing carries (BearingQuality.elevation): with ap_height it observes the map's scale; false = azimuths only, as the paper
    use_elevation: true
    # radians; lower elevations are not used (a planar array saturates at the horizon: there the measured elevation is biased low)
    elevation_min: 0.1
    # Huber threshold of the bearing factors, in sigmas
    huber_k: 1.345
    # use the growth of the message covariance between keyframes when positive definite
    use_odom_covariance: true
    # x, y, z, roll, pitch, yaw odometry std per metre travelled (m/m, rad/m)
    odom_sigma_per_m: [0.05, 0.05, 0.01, 0.005, 0.005, 0.03]
    # x, y, z, roll, pitch, yaw odometry std of every keyframe step (m, rad)
    odom_sigma_floor: [0.01, 0.01, 0.005, 0.002, 0.002, 0.005]
    # odometry yaw std per radian turned
    odom_yaw_sigma_per_rad: 0.02
    # radians; std of each keyframe's roll and pitch about the odometry's (gravity)
    tilt_sigma: 0.02
    # x, y, z, roll, pitch, yaw std of the first keyframe in map (m, rad)
    initial_pose_sigma: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
    # metres the APs hang above the radio: the height prior (azimuths cannot observe it; elevations measure it against the map's scale)
    ap_height: 2.0
    # metres; std of the AP height prior
    ap_height_sigma: 0.3
    # bearings an unknown AP needs before triangulation
    ap_min_bearings: 8
    # radians the triangulating rays must span, seen from the AP
    ap_min_spread: 0.5
    # radians; triangulation inlier threshold
    ap_inlier_angle: 0.35
    # bearings after which an AP that cannot be triangulated starts at the RSSI peak
    ap_fallback_bearings: 120
    # metres; std of the weak prior of an AP started at the RSSI peak
    ap_prior_sigma: 2.0
    # radians; an AP whose recent bearings miss it by more than this is re-initialised
    ap_reinit_residual: 0.8
    # recent bearings the re-initialisation test looks at
    ap_reinit_window: 25
    # iSAM2 step: gauss_newton or dogleg
    optimizer: "gauss_newton"
    # iSAM2 relinearisation threshold of the keyframe poses (tangent-space norm)
    relinearize_threshold: 0.1
    # metres; iSAM2 relinearisation threshold of the AP positions
    ap_relinearize_threshold: 0.25
    # iSAM2 checks relinearisation every this many updates
    relinearize_skip: 1
    # seconds of keyframes the smoother keeps (APs always stay); 0 = the whole graph
    fixed_lag: 180.0
    # with a fixed lag: keep every factor of the run for the batch optimum (wais run turns it on); off, the graph forgets what has left its window and a live node's memory stays flat
    batch_history: false
    # YAML AP map loaded at start (if it exists) and written on shutdown; empty = none
    ap_map_file: ""
    # loaded APs get a prior of their saved covariance times this (a height the map did not observe: ap_height_sigma's)
    ap_map_prior_scale: 4.0
    # fuse UWB ranges (uwb_range_topic) beside the bearings; nothing changes without any
    use_uwb: true
    # topic of the incoming UWB ranges
    uwb_range_topic: "uwb/range"
    # surveyed UWB anchors as 'ID=x,y,z' (map frame, metres); others are mapped as landmarks
    anchors: []
    # x, y, z, roll, pitch, yaw of the UWB tag's antenna in base_link (metres, radians)
    tag_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # metres; no range is trusted more than this (nor one that comes without its std)
    uwb_range_sigma: 0.1
    # Huber threshold of the range factors, in sigmas
    uwb_huber_k: 1.345
    # metres; a range this far from its settled anchor's estimate is an outlier (NLOS)
    uwb_gate: 2.0
    # range bias state: common (one for every link), per_anchor (one per link) or none
    uwb_bias: "common"
    # metres; the range bias the estimate starts from
    uwb_bias_initial: 0.0
    # metres; std of the prior of the range bias
    uwb_bias_sigma: 5.0
    # metres per sqrt(second); random walk of the range bias between keyframes
    uwb_bias_walk: 0.005
    # seconds one bias (and scale) variable serves the ranges before the next continues its random walk
    uwb_bias_period: 5.0
    # estimate a range scale error beside the bias (a fast ranging clock reads every range some percent long; Plaza's 7%) once the fused ranges spread 3 m (std), against the surveyed anchors or, with mapped ones, the odometry's length; needs uwb_bias common or per_anchor
    uwb_range_scale: false
    # std of the prior of the range scale error (0.1 = 10%)
    uwb_scale_sigma: 0.1
    # per sqrt(second); random walk of the range scale error between keyframes
    uwb_scale_walk: 0.0001
    # metres; std of a surveyed anchor's position
    uwb_anchor_sigma: 0.02
    # metres an unknown anchor stands above the tag (ranges from a plane cannot see it)
    uwb_anchor_height: 0.0
    # metres; std of the unknown anchors' height prior
    uwb_anchor_height_sigma: 1.0
    # ranges an unknown anchor needs before it is multilaterated
    uwb_anchor_min_ranges: 40
    # metres the tag positions of those ranges must span in every direction
    uwb_anchor_min_spread: 3.0
    # metres; an unknown anchor whose recent ranges miss it by more is re-multilaterated
    uwb_reinit_residual: 1.0
    # recent ranges the re-multilateration test looks at
    uwb_reinit_window: 40
    # map walls from the ranges' reflections in the graph (virtual transmitters: the wall, the anchor and the pose in one factor per reflection) and publish them on uwb/walls; needs use_uwb
    use_uwb_walls: false
    # metres; std of a reflection's excess (its TDoA x c)
    uwb_wall_sigma: 0.05
    # metres; a reflection is a wall's when the wall predicts its excess this closely
    uwb_wall_gate: 0.15
    # reflections no wall explains that must agree on a new wall before it starts
    uwb_wall_min_support: 40
    # metres per sqrt(second); without odometry (range_only, or wais run on ranges alone), the random walk that stands in for it between keyframes
    range_only_walk: 0.5
    # no odometry: odom_topic is not read and each UWB range gets a stand-in odometry message at its stamp (range_only_walk), as wais run does for a recording of ranges alone; needs use_uwb
    range_only: false
    # newest keyframes wais/path carries (0 = every keyframe since the start; wais run writes them all, for wais eval)
    path_max_poses: 2000
    # seconds of keyframes an odometry scale error is fitted over (from the estimate the elevations and ranges shape) and taken out of the next steps; 0 = none
    odom_scale_window: 0.0
    # arrays at APs that measure the robot's bearing (its header.frame_id names the array), as 'FRAME=known|erroneous,x,y,z,yaw' in map or 'FRAME=unknown,z,yaw'
    ap_side_arrays: []
    # metres; horizontal std of the given position of an erroneous AP-side array
    ap_side_position_sigma: 1.0
uwb_node:
  ros__parameters:
    # seconds between two summary lines of the node's counters in the log; 0 = never
    summary_period: 30.0
    # CIR: a path must exceed this many noise RMS amplitudes (the noise floor)
    threshold_sigma: 6.0
    # CIR: taps before the strongest peak searched for an earlier first path
    search_back: 60
    # CIR: weakest reflection kept, dB relative to the first path
    min_reflection_db: -20.0
    # CIR: a peak this many dB or more under a stronger one near it is its side lobe
    side_lobe_db: -16.0
    # CIR: how far (taps) a pulse's side lobes reach
    side_lobe_taps: 4.0
    # CIR: strongest reflections kept per CIR
    max_reflections: 8
    # CIR: reflections searched up to this excess length
    max_excess_m: 30.0
    # CIR: signal bandwidth for the SNR-based range sigma (DW1000 channel 2: 499.2 MHz)
    bandwidth_hz: 499200000.0
    # CIR: range sigma at infinite SNR (clock and antenna-delay errors)
    sigma_floor_m: 0.05
    # UWB source: 'serial' (DWM1001 UART shell), 'log' (DecaRanging log of a DW1000) or 'bag'
    source: "serial"
    # log/bag: the DecaRanging log (.log or .log.gz) or recording to replay
    path: ""
    # serial: the DWM1001's serial device (UART shell, 115200 Bd)
    port: "/dev/ttyACM0"
    # serial: baud rate of the DWM1001 UART
    baudrate: 115200
    # log/bag: replay speed relative to the recorded time; 0 = fast
    rate: 1.0
    # log/bag: start again at the end
    loop: false
    # anchors as 'ID=x,y,z' (map frame, metres); empty = unknown, to be estimated
    anchors: []
    # only this tag's ranges and CIRs (empty = every tag)
    tag_id: ""
    # x, y, z, roll, pitch, yaw of the tag's frame in base_link (metres, radians)
    tag_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # log: the anchor ID written (a DecaRanging log names none)
    source_anchor_id: "A0"
    # log/serial: the tag ID written (a DecaRanging log and the DWM1001 shell name none)
    source_tag_id: "T0"
    # frame of the tag, written to the messages' frame_id
    frame_id: "uwb_tag"
    # topic the CIRs are published on
    cir_topic: "uwb/cir"
    # topic the ranges are published on
    range_topic: "uwb/range"
    # fix: a cycle's ranges (one per anchor) must lie within this, seconds
    fix_window_s: 0.5
    # fix: 2D at the tag's height (tag_pose z above the floor); false = 3D if anchors allow
    fix_2d: true
    # fix: Huber threshold, sigmas (residuals beyond it weigh as 1/|r|)
    fix_huber_sigma: 1.5
    # fix: a range this many sigmas off is dropped (NLOS) while the rest over-determine
    fix_outlier_sigma: 4.0
    # fix: range sigma when a range carries none (range_sigma 0), metres
    fix_range_sigma_m: 0.1
    # fix: estimate a common range bias when the anchors over-determine it
    fix_estimate_bias: true
    # fix: sigma of the running bias estimate held as a prior on each fix's bias
    fix_bias_prior_sigma_m: 0.05
    # fix: anchors within this of one plane are coplanar (2D fix at the tag height)
    fix_planar_tolerance_m: 0.2
    # tracker: 'range' (an EKF update per range) or 'fix' (the paper: LS fixes as observations)
    track_mode: "range"
    # tracker: the tag's unknown acceleration, 1-sigma, m/s^2 (the process noise Q)
    track_accel_sigma: 1.0
    # tracker: an observation whose innovation exceeds this many sigmas is refused
    track_gate_sigma: 4.0
    # tracker: no accepted update for this long restarts the track from the next fix
    track_timeout_s: 3.0
    # tracker: 1-sigma of the velocity when a track starts, m/s
    track_initial_speed_sigma: 1.0
    # tracker (range mode): prior 1-sigma of each anchor's own range offset beyond the common bias, then estimated as a state of the EKF; 0 = no per-link states
    track_link_sigma_m: 0.03
    # tracker: random walk of each per-link offset, m per sqrt(s)
    track_link_walk: 0.002
    # tracker: > 0 = also a fixed-lag RTS-smoothed track, each state with this to twice this of later ranges behind it, seconds (the real-time track unchanged); 0 = none
    track_smooth_lag_s: 0.0
    # walls: map walls from the ranges' reflections
    walls_enabled: true
    # walls: angle bin of the voting, degrees
    walls_angle_step_deg: 1.0
    # walls: offset bin of the voting, metres
    walls_offset_step_m: 0.05
    # walls: walls searched this far from the first anchor, metres
    walls_max_offset_m: 40.0
    # walls: a reflection is a wall's when the wall predicts its excess this closely, m
    walls_gate_m: 0.15
    # walls: reflections a wall needs to be mapped
    walls_min_support: 40
    # walls: ... and at least this fraction of the buffered ranges with reflections
    walls_min_fraction: 0.1
    # walls: reflections are used while the tag's position sigma is below this, m
    walls_max_tag_sigma_m: 0.2
    # walls: reflections kept (the oldest are dropped)
    walls_buffer: 20000
    # walls: how often the walls are re-derived, s
    walls_update_period_s: 2.0
    # topic the tracked tag is published on (Odometry)
    pose_topic: "uwb/pose"
    # topic the fixed-lag smoothed tag is published on (Odometry; track_smooth_lag_s > 0)
    pose_smoothed_topic: "uwb/pose_smoothed"
    # topic the mapped walls are published on (latched)
    walls_topic: "uwb/walls"
    # frame of the anchors, the tracked tag and the walls
    map_frame: "map"
