# Companion of one Bearing (same header and txmac): how much the graph may trust it.
# Published on /bearing/quality; WiROS consumers ignore it, the Bearing fields stay WiROS.
std_msgs/Header header
uint8[] txmac
# PCAB: largest eigenvalue of the spatial covariance over the sum of its eigenvalues, in (0, 1].
float64 confidence
# Suggested standard deviation of aoa[0], radians.
float64 sigma
# CSI packets in the window the bearing came from.
uint32 n_packets
# False when no phase compensation was found for this radio and channel.
bool calibrated
# Elevation of the direct path above the radio's x-y plane, radians in [0, pi/2]; NaN when the
# array cannot measure it (a linear array, or an algorithm without elevation). A planar array
# cannot tell above from below: the AP is taken to be above the radio.
float64 elevation
# Suggested standard deviation of elevation, radians (NaN with it); it grows towards the horizon
# as 1 / tan(elevation), so a consumer may re-evaluate it at a predicted elevation.
float64 elevation_sigma
