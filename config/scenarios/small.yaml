# A small, quick scenario for tests and CI: one 10 x 8 m room, two APs mostly in line of sight,
# 55 s of driving loops with drifting wheel odometry, a calibrated radio.
name: small
description: 10 x 8 m room, 2 APs in line of sight, 55 s loops, calibrated radio, drifting wheel odometry
duration_s: 55
start_time_s: 1700000000.0

materials:
  concrete: {penetration_db: 14.0, reflection_db: 5.0}
  drywall: {penetration_db: 6.0, reflection_db: 9.0}

floor:
  origin: [0.0, 0.0]
  size: [10.0, 8.0]
  ap_mount_height: 2.4
  walls:
    - {from: [0, 0], to: [10, 0], material: concrete}
    - {from: [10, 0], to: [10, 8], material: concrete}
    - {from: [10, 8], to: [0, 8], material: concrete}
    - {from: [0, 8], to: [0, 0], material: concrete}
    - {from: [5, 0], to: [5, 2.5], material: drywall}

access_points:
  - {mac: "02:57:a1:00:05:01", position: [1.5, 6.8, 2.4], channel: 42, bandwidth: 80, tx_power_dbm: 15.0, packet_rate_hz: 8.0}
  - {mac: "02:57:a1:00:05:02", position: [8.8, 1.2, 2.4], channel: 42, bandwidth: 80, tx_power_dbm: 15.0, packet_rate_hz: 8.0}

radio:
  rx_id: wais
  frame_id: wifi_radio
  rx_position: [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]
  radio_pose: [0.05, 0.0, 0.3, 0.0, 0.0, 0.0]
  hardware_seed: null
  chip_quirks: none

channel:
  reflection_order: 1
  path_loss_exponent: 2.0
  shadowing_db: 2.0
  shadowing_distance_m: 3.0

robot:
  route:
    - [2.0, 4.0]
    - [8.0, 4.0]
    - [8.0, 6.5]
    - [2.5, 6.5]
  alternate: true
  speed_range: [0.6, 1.0]
  stop_probability: 0.0

odometry:
  model: wheel
  rate_hz: 20.0
  overrides: {yaw_bias_sigma: 0.003, scale_sigma: 0.04}
