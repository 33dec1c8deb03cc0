# A short recording for `wais calibrate` (the WAIS paper, Section 5.2 and Fig. 10a): the robot
# drives and turns around one transmitter at a known position in an open, low-multipath hall,
# with ground truth. Same radio as `office` (same hardware offsets, channel and rx_id), so the
# compensation computed from this recording fixes `office`.
extends: office
name: calibration
description: 2 min around one AP at a known spot in an open hall, same radio as office, for wais calibrate
duration_s: 120

materials:
  absorber: {penetration_db: 30.0, reflection_db: 25.0}

floor:
  origin: [0.0, 0.0]
  size: [14.0, 14.0]
  ap_mount_height: 0.8
  walls:
    - {from: [0, 0], to: [14, 0], material: absorber}
    - {from: [14, 0], to: [14, 14], material: absorber}
    - {from: [14, 14], to: [0, 14], material: absorber}
    - {from: [0, 14], to: [0, 0], material: absorber}

access_points:
  - {mac: "02:57:a1:00:0c:01", position: [7.0, 7.0, 0.8], channel: 42, bandwidth: 80, tx_power_dbm: 10.0, packet_rate_hz: 20.0}

channel:
  shadowing_db: 1.0

robot:
  route:                     # a 3 x 3 m square around the transmitter, then across it
    - [5.5, 5.5]
    - [8.5, 5.5]
    - [8.5, 8.5]
    - [5.5, 8.5]
    - [5.5, 6.2]
    - [8.5, 7.6]
  alternate: true
  speed_range: [0.2, 0.4]
  stop_probability: 0.3
  stop_duration_s: [0.5, 2.0]
