# muTrack 2022, AP5: a bcm4366c0 AP capturing phones on rx cores 0, 1, 3 (2.4 GHz channel 6,
# 20 MHz). Data: github yanbozhang003/muTrack (MIT, copyright Yanbo Zhang), see
# shared/data/wifi/mutrack-2022/SOURCE.md. From the repository root (installed:
# share/wais_ros/config/datasets/mutrack/; compensation_dir is relative to this file):
#   wais ingest CSI_2G_20M_AP5_tr1_loc3.pcap --params config/datasets/mutrack/AP5.yaml \
#     --radiotap RTH_2G_20M_tr1_loc3.pcap --out B
#   wais run B --params config/datasets/mutrack/AP5.yaml --out O     # /bearing per client MAC
# The AP at room (0, -5.29), radio +x = room +y (yaw 90 deg); the array
# lies along the radio's y axis, +x (bearing 0) is its broadside into the room, as the upstream
# ground-truth formulas have it (atan(dy/dx) for AP2/AP3, atan(-dx/dy) for AP5).
#
# Convention found from the data (undocumented upstream): the cores sit in numeric order along
# the array with core 0 at +y and core 3 at -y (5.75 cm apart), and the upstream calib/ offsets
# are applied as the upstream code does, CSI * exp(-j offset). Of the 6 orders x 2 signs, this
# one gives the lowest and most even error over the three APs (PCAB, D1 at six spots: 21, 18,
# 24 deg); a wrong order shows as a consistent pattern across spots (bearings pushed to the
# other side of broadside: 85-99 deg off; or good at one AP only, 12 deg at AP2, 43-46 deg at
# AP3/AP5). The compensation file is those offsets in the WiROS format
# (wais_ros.tools.evaluation.mutrack.authors_phasors). Figures: README, "Real captures".
csi_node:
  ros__parameters:
    chip: "bcm4366c0"
    rx_id: "mutrack-AP5"
    frame_id: "mutrack_AP5"
    channels: [6]
processing_node:
  ros__parameters:
    # antennas in rx_chains order (cores 0, 1, 3): y = +5.75, 0, -5.75 cm
    rx_position: [0.0, 0.0575, 0.0, 0.0, 0.0, -0.0575]
    rx_chains: [0, 1, 3]
    # relative to this file: the folder beside it
    compensation_dir: "compensation"
    # joint AoA-ToF MUSIC (processing_node.ula_tof): separates paths by delay that the 3
    # antennas alone merge; D1 median 9 / 14 / 14 deg at AP2 / AP3 / AP5 against PCAB's 21 / 18 / 24
    algo: "ula_tof"
    # RSSI 0 = unknown (plain Nexmon payload); with --radiotap the monitor's -30..-55 dBm
    rssi_threshold: -100.0
    # a linear array sees a half plane: its front
    search_min_deg: -90.0
    search_max_deg: 90.0
    # three antennas in these rooms rarely see one path dominate (confidence 0.6-0.75)
    min_confidence: 0.0
