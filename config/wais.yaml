# Default parameters of the three wais-ros nodes (ROS 2 --params-file format).
# The same file works with `csi_node --ros-args --params-file config/wais.yaml` and with
# `wais run BAG --params config/wais.yaml`. Every parameter is listed at its default.
csi_node:
  ros__parameters:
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
    # topic the frames are published on
    topic: "/csi"
processing_node:
  ros__parameters:
    # antenna positions x0,y0,x1,y1,... in metres, radio frame
    rx_position: [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]
    # dBm; frames weaker than this are not used
    rssi_threshold: -65.0
    # bearing algorithm: pcab, fft, music or spotfi
    algo: "pcab"
    # folder of WiROS {rx_id}-{chan}.npy phase compensation
    compensation_dir: ""
    # 'bcm4366c0' applies that chip's empirical corrections
    chip_quirks: "none"
    # topic of the incoming CSI
    csi_topic: "/csi"
    # topic the bearings are published on
    bearing_topic: "/bearing"
    # topic of the BearingQuality companion of each bearing
    quality_topic: "/bearing/quality"
    # seconds of an AP's recent CSI per bearing (the paper: 0.5-1)
    window_s: 1.0
    # seconds between two bearings of one AP
    hop_s: 0.5
    # packets a window needs before it gives a bearing
    min_packets: 3
    # at most this many recent packets per window (WiROS: 40)
    max_packets: 40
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
    # windows whose confidence (largest eigenvalue share) is below this give no bearing
    min_confidence: 0.0
    # dB below the strongest antenna at which an antenna counts as dead (frame dropped)
    dead_antenna_db: -30.0
wifi_graph_node:
  ros__parameters:
    # x, y, z, roll, pitch, yaw of the radio frame in base_link (metres, radians)
    radio_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # global frame the corrected poses and the AP map are in
    map_frame: "map"
    # frame of the incoming odometry
    odom_frame: "odom"
    # robot body frame
    base_frame: "base_link"
    # topic of the incoming odometry
    odom_topic: "/odom"
    # topic of the incoming bearings
    bearing_topic: "/bearing"
    # topic of the BearingQuality companions of the bearings
    bearing_quality_topic: "/bearing/quality"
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
    # loaded APs get a prior of their saved covariance times this
    ap_map_prior_scale: 4.0
