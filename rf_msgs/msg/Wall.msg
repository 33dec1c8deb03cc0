# A reflecting wall: the line a x + b y + c = 0 in the header's frame, a^2 + b^2 = 1.
string id
float64 a
float64 b
float64 c
# The observed extent.
geometry_msgs/Point start
geometry_msgs/Point end
# Metres, 1-sigma of the wall's offset.
float64 sigma
