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
