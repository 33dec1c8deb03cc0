# The walls mapped from UWB reflections (or the truth from the simulator).
std_msgs/Header header
Wall[] walls
