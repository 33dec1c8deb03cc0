# A floor of an office building, like one run of the WAIS dataset (the paper, Section 7):
# 30 x 20 m, a corridor with rooms either side, five APs near the ceiling (two in the corridor,
# three inside rooms, so part of the run is NLOS), ~22 minutes and 400+ m of driving with
# revisits, VIO odometry. The radio is uncalibrated (hardware phase offsets), as a real one is:
# calibrate it with the `calibration` scenario (same radio, same channel).
#
# Copy this file and edit it into your own building: coordinates are metres in `map`,
# x east, y north, z up; the robot's base_link is on the floor.
name: office
description: 30 x 20 m office, 5 APs (3 in rooms), 22 min / 400+ m with revisits, uncalibrated radio, VIO
duration_s: 1320
start_time_s: 1700000000.0

materials:                   # losses in dB: through the material, and on reflecting off it
  concrete: {penetration_db: 14.0, reflection_db: 5.0}
  drywall: {penetration_db: 6.0, reflection_db: 9.0}
  glass: {penetration_db: 3.0, reflection_db: 7.0}

floor:
  origin: [0.0, 0.0]
  size: [30.0, 20.0]
  ap_mount_height: 2.6       # what the operator knows: APs hang 2.6 m up (the graph's ap_height)
  walls:                     # vertical, floor to ceiling; door gaps are simply left out
    # outer walls
    - {from: [0, 0], to: [30, 0], material: concrete}
    - {from: [30, 0], to: [30, 20], material: concrete}
    - {from: [30, 20], to: [0, 20], material: concrete}
    - {from: [0, 20], to: [0, 0], material: concrete}
    # south side of the corridor (y = 8.5), doors at x 4-5.2, 14-15.2, 24-25.2
    - {from: [0, 8.5], to: [4, 8.5], material: concrete}
    - {from: [5.2, 8.5], to: [14, 8.5], material: concrete}
    - {from: [15.2, 8.5], to: [24, 8.5], material: concrete}
    - {from: [25.2, 8.5], to: [30, 8.5], material: concrete}
    # north side of the corridor (y = 11): a meeting room with a door at x 5-6.2, a glass
    # front with a door at x 17-18.2, then open plan (no wall) from x 21
    - {from: [0, 11], to: [5, 11], material: drywall}
    - {from: [6.2, 11], to: [17, 11], material: glass}
    - {from: [18.2, 11], to: [21, 11], material: drywall}
    # rooms south of the corridor
    - {from: [10, 0], to: [10, 8.5], material: drywall}
    - {from: [20, 0], to: [20, 8.5], material: drywall}
    # rooms north of the corridor: a meeting room and an open-plan office with a pillar
    - {from: [12, 11], to: [12, 20], material: drywall}
    - {from: [21, 14.5], to: [21, 15.5], material: concrete}
    - {from: [21, 15.5], to: [22, 15.5], material: concrete}
    - {from: [22, 15.5], to: [22, 14.5], material: concrete}
    - {from: [22, 14.5], to: [21, 14.5], material: concrete}

access_points:               # near the ceiling; channel 42 = 5210 MHz, 80 MHz wide
  - {mac: "02:57:a1:00:00:01", position: [7.5, 9.75, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 3.2}
  - {mac: "02:57:a1:00:00:02", position: [21.5, 9.75, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 3.2}
  - {mac: "02:57:a1:00:00:03", position: [2.5, 2.5, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 3.2}
  - {mac: "02:57:a1:00:00:04", position: [17.0, 3.0, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 3.2}
  - {mac: "02:57:a1:00:00:05", position: [26.0, 17.5, 2.6], channel: 42, bandwidth: 80, tx_power_dbm: 18.0, packet_rate_hz: 3.2}

radio:                       # the receiver on the robot (an RT-AC86U-like 4-antenna radio)
  rx_id: wais                # Wifi.rx_id, and the prefix of its compensation files
  frame_id: wifi_radio       # Wifi.header.frame_id
  rx_position: [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]   # square array, 19 mm side
  radio_pose: [0.1, 0.0, 0.35, 0.0, 0.0, 0.0]   # x y z roll pitch yaw of the radio in base_link
  hardware_seed: 4366        # fixed per-antenna phase offsets of THIS radio; null = calibrated
  chip_quirks: bcm4366c0     # none | bcm4366c0 (rotated raw bins, bad subcarrier +2)
  rssi_threshold: -65.0      # written to params.yaml for the processing node
  noise_figure_db: 7.0
  sensitivity_dbm: -82.0     # packets weaker than this are lost
  detection_delay_ns: 150.0  # packet detection delay, uniform 0..this
  agc_step_db: 1.0
  rssi_jitter_db: 1.0
  random_loss: 0.02          # independent packet losses
  burst_enter: 0.01          # Gilbert-Elliott burst losses: P(good -> bad), P(bad -> good)
  burst_exit: 0.3

channel:
  reflection_order: 1        # 0: direct only; 1: + first-order reflections; 2: + second (~2.5x slower)
  path_loss_exponent: 2.0    # log-distance exponent on top of explicit wall losses
  shadowing_db: 3.0          # log-normal shadowing, standard deviation
  shadowing_distance_m: 3.0  # and decorrelation distance

robot:
  # waypoints driven in a loop (through corridor doors into every room), reversed every lap
  route:
    - [2.0, 9.75]
    - [4.6, 9.75]
    - [4.6, 6.0]
    - [8.0, 6.0]
    - [8.0, 2.0]
    - [2.0, 2.0]
    - [2.0, 6.0]
    - [4.6, 6.0]
    - [4.6, 9.75]
    - [14.6, 9.75]
    - [14.6, 6.0]
    - [18.0, 5.0]
    - [18.0, 1.5]
    - [12.0, 1.5]
    - [12.0, 6.0]
    - [14.6, 6.0]
    - [14.6, 9.75]
    - [24.6, 9.75]
    - [24.6, 6.0]
    - [28.0, 6.0]
    - [28.0, 2.0]
    - [22.0, 2.0]
    - [22.0, 6.0]
    - [24.6, 6.0]
    - [24.6, 9.75]
    - [25.6, 9.75]
    - [25.6, 13.0]
    - [28.0, 13.0]
    - [28.0, 18.5]
    - [14.0, 18.5]
    - [14.0, 13.0]
    - [17.6, 13.0]
    - [17.6, 9.75]
    - [5.6, 9.75]
    - [5.6, 13.0]
    - [10.0, 13.0]
    - [10.0, 18.5]
    - [2.0, 18.5]
    - [2.0, 13.0]
    - [5.6, 13.0]
    - [5.6, 9.75]
  alternate: true
  speed_range: [0.3, 1.0]    # m/s, drawn per straight segment
  acceleration: 0.5          # m/s^2
  yaw_rate: 0.8              # rad/s, turning in place at waypoints
  yaw_acceleration: 1.5      # rad/s^2
  stop_probability: 0.15     # chance of a stop at a waypoint
  stop_duration_s: [1.0, 5.0]

odometry:
  model: vio                 # vio | lio | wheel (drift presets of wais_ros/sim/odometry.py)
  rate_hz: 20.0
  overrides: {}              # e.g. {yaw_bias_sigma: 0.0001, jump_rate: 0.0}
