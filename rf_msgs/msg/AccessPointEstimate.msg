# One access point of the map: where it is and how sure we are.
uint8[] txmac
# Map frame, metres.
geometry_msgs/Point position
# Row-major 3x3 position covariance, m^2.
float64[9] covariance
# Bearings fused so far.
uint32 n_bearings
