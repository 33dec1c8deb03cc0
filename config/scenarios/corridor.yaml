# The hard case: a long corridor with the access points in rooms behind its walls, so most of
# the run is NLOS and the strongest path is often a reflection.
name: corridor
description: 40 m corridor, 4 APs behind walls (mostly NLOS), 5 min up and down, calibrated radio, LIO
duration_s: 300
start_time_s: 1700000000.0

materials:                   # thick walls: the way round through a door can beat the way through
  concrete: {penetration_db: 25.0, reflection_db: 4.0}
  brick: {penetration_db: 15.0, reflection_db: 6.0}
  drywall: {penetration_db: 6.0, reflection_db: 9.0}

floor:
  origin: [0.0, 0.0]
  size: [40.0, 8.0]
  ap_mount_height: 2.6
  walls:
    - {from: [0, 0], to: [40, 0], material: concrete}
    - {from: [40, 0], to: [40, 8], material: concrete}
    - {from: [40, 8], to: [0, 8], material: concrete}
    - {from: [0, 8], to: [0, 0], material: concrete}
    # the corridor, y 3..5, with one door on each side
    - {from: [0, 3], to: [19, 3], material: concrete}
    - {from: [20.2, 3], to: [40, 3], material: concrete}
    - {from: [0, 5], to: [29, 5], material: brick}
    - {from: [30.2, 5], to: [40, 5], material: brick}
    # room dividers
    - {from: [10, 0], to: [10, 3], material: drywall}
    - {from: [25, 0], to: [25, 3], material: drywall}
    - {from: [15, 5], to: [15, 8], material: drywall}
    - {from: [28, 5], to: [28, 8], material: drywall}

access_points:
  - {mac: "02:57:a1:00:0d:01", position: [6.0, 6.5, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 4.0}
  - {mac: "02:57:a1:00:0d:02", position: [17.0, 1.2, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 4.0}
  - {mac: "02:57:a1:00:0d:03", position: [31.0, 6.8, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 4.0}
  - {mac: "02:57:a1:00:0d:04", position: [37.0, 1.0, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 4.0}

radio:
  rx_id: wais
  frame_id: wifi_radio
  rx_position: [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]
  radio_pose: [0.0, 0.0, 0.35, 0.0, 0.0, 1.5707963267948966]   # mounted turned by 90 degrees
  hardware_seed: null
  chip_quirks: none

channel:
  reflection_order: 2        # the hard case: double bounces along the corridor too
  path_loss_exponent: 2.0
  shadowing_db: 3.0
  shadowing_distance_m: 3.0

robot:
  route:
    - [1.0, 4.0]
    - [39.0, 4.0]
  speed_range: [0.3, 1.0]
  stop_probability: 0.3

odometry:
  model: lio
  rate_hz: 20.0
