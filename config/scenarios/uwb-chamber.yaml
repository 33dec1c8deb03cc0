# The UWB paper's anechoic-chamber experiment (Section IV-A, Fig. 4/5): one anchor and one tag
# 7.010 m apart, one metal panel 4.699 m from the anchor and 4.547 m from the tag. The chamber
# absorbs everything else, so each CIR holds two paths: the direct one and the panel's, 2.236 m
# (7.46 ns) longer. The panel is placed where those distances put its specular point and turned
# to reflect there. The tag stands still; 30 s of exchanges, a beacon every 0.3 s.
name: uwb-chamber
description: UWB paper IV-A anechoic chamber, 1 anchor, 1 static tag 7.010 m away, 1 metal panel
duration_s: 30
start_time_s: 1700000000.0

materials:
  metal: {penetration_db: 40.0, reflection_db: 1.0}

floor:
  origin: [0.0, 0.0]
  size: [10.0, 6.0]
  walls:                     # the panel, 1 m wide, its specular point at (4.605242, 4.013774)
    - {from: [4.105292, 4.020844], to: [5.105192, 4.006703], material: metal}

radio:                       # the robot's Wi-Fi radio (unused here: no access points)
  rx_position: [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]
  hardware_seed: null

robot:
  route: [[8.010, 1.0]]      # one waypoint: the tag's stand, 7.010 m east of the anchor

odometry:
  model: wheel
  rate_hz: 20.0

uwb:
  beacon_period_s: 0.3
  materials:
    metal: {penetration_db: 40.0, reflection_db: 1.0, excess_delay_m: 0.0}
  anchors:
    - {id: A0, position: [1.0, 1.0, 1.2]}
  tag: {id: T0, pose: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]}   # on its stand, at the anchor's height
