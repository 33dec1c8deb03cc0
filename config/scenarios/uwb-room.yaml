# The UWB paper's room (Section IV-B, Fig. 7/8): three walls of a rectangular 8 x 6 m room (the
# east side open), 6 anchors in the field at 1.5 m, a tag carried at 1.2 m through 19
# waypoints, a beacon every 0.3 s per anchor. Concrete walls: each first-order reflection is
# a virtual transmitter behind its wall, which is what maps the walls.
name: uwb-room
description: UWB paper IV-B room, 3 walls, 6 anchors, a tag walked through 19 waypoints
duration_s: 90
start_time_s: 1700000000.0

materials:
  concrete: {penetration_db: 14.0, reflection_db: 5.0}

floor:
  origin: [-1.0, -1.0]
  size: [11.0, 8.0]
  walls:
    - {from: [0, 0], to: [8, 0], material: concrete}   # south
    - {from: [0, 0], to: [0, 6], material: concrete}   # west
    - {from: [0, 6], to: [8, 6], material: concrete}   # north

radio:                       # the Wi-Fi radio (unused here: no access points)
  rx_position: [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]
  hardware_seed: null

robot:                       # a person walking the 19 waypoints, pausing at some
  route:
    - [1.5, 1.5]
    - [3.0, 1.5]
    - [4.5, 1.5]
    - [6.0, 1.5]
    - [7.0, 2.2]
    - [6.0, 3.0]
    - [4.5, 3.0]
    - [3.0, 3.0]
    - [1.5, 3.0]
    - [1.2, 4.0]
    - [1.5, 4.8]
    - [3.0, 4.8]
    - [4.5, 4.8]
    - [6.0, 4.8]
    - [7.0, 4.2]
    - [6.5, 3.8]
    - [5.0, 3.9]
    - [3.5, 3.9]
    - [2.0, 2.3]
  speed_range: [0.5, 0.9]
  acceleration: 0.6
  yaw_rate: 1.5
  yaw_acceleration: 3.0
  stop_probability: 0.3
  stop_duration_s: [0.5, 2.0]

odometry:
  model: wheel
  rate_hz: 20.0

uwb:
  beacon_period_s: 0.3       # each anchor ranges with the tag once per period, in turn
  radio:                     # DW1000-like radios (defaults: a DWM1001 on channel 5; every field
    clock_ppm: 10.0          # of UwbRadioSpec in wais_ros/tools/sim/uwb.py): crystal offset, 1-sigma
    reply_delay_s: 0.0003    # double-sided TWR reply delay on both sides
  materials:                 # 6.5 GHz through 20 cm of concrete; (sqrt(eps) - 1) x thickness
    concrete: {penetration_db: 25.0, reflection_db: 6.0, excess_delay_m: 0.25}
  anchors:
    - {id: A1, position: [0.8, 0.8, 1.5]}
    - {id: A2, position: [4.0, 1.0, 1.5]}
    - {id: A3, position: [7.4, 0.8, 1.5]}
    - {id: A4, position: [7.4, 5.2, 1.5]}
    - {id: A5, position: [4.0, 5.0, 1.5]}
    - {id: A6, position: [0.8, 5.2, 1.5]}
  tag: {id: T0, pose: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]}
