# One two-way range between an anchor and a tag, with the reflections found in its CIR.
# stamp = time of the ranging exchange; frame_id = the tag's frame.
std_msgs/Header header
string anchor_id
string tag_id
# Metres: the two-way-ranging distance of the first path.
float64 range
# Metres, 1-sigma; 0 = unknown.
float64 range_sigma
# Map frame, metres; NaN when unknown.
geometry_msgs/Point anchor_position
# Metres: per reflected path, its path length minus the first path's (TDoA x c), ascending.
float64[] reflection_excess
# dB relative to the first path, same order.
float64[] reflection_power
