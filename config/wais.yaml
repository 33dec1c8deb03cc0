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
