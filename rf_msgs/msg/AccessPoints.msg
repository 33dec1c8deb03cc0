# The access points heard by the radio (WiROS).
std_msgs/Header header
Station[] aps
