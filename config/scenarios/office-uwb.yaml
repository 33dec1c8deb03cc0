# `office` with UWB as well as Wi-Fi: seven anchors, one per room or corridor stretch, a tag on
# the robot. The same walls that reflect and block Wi-Fi reflect and block UWB, with UWB's own
# losses and the excess delay of going through them (NLOS ranges read long; through two
# concrete walls the first path is lost and so is the exchange). Ranges only, as a DWM1001
# reports them: the CIRs of 22 minutes and 7 anchors would be ~500 MB (record_cir: true).
extends: office
name: office-uwb
description: office with 7 UWB anchors and a tag on the robot (Wi-Fi and UWB, NLOS through walls)

uwb:
  beacon_period_s: 0.3
  record_cir: false
  materials:                 # at 6.5 GHz: loss through, loss on reflection, excess delay
    concrete: {penetration_db: 25.0, reflection_db: 6.0, excess_delay_m: 0.25}
    drywall: {penetration_db: 5.0, reflection_db: 10.0, excess_delay_m: 0.02}
    glass: {penetration_db: 4.0, reflection_db: 7.0, excess_delay_m: 0.01}
  anchors:                   # one per room or corridor stretch, 2.2 m up
    - {id: A1, position: [3.0, 9.75, 2.2]}     # corridor, west
    - {id: A2, position: [27.0, 9.75, 2.2]}    # corridor, east
    - {id: A3, position: [5.0, 4.0, 2.2]}      # south-west room
    - {id: A4, position: [15.0, 4.0, 2.2]}     # south-middle room
    - {id: A5, position: [25.0, 4.0, 2.2]}     # south-east room
    - {id: A6, position: [6.0, 15.5, 2.2]}     # meeting room
    - {id: A7, position: [20.0, 17.0, 2.2]}    # open-plan office
  tag: {id: T0, pose: [-0.1, 0.0, 0.5, 0.0, 0.0, 0.0]}
