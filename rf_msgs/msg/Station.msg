# An access point heard by the radio (WiROS).
std_msgs/Header header
uint8[6] mac
int32 channel
int32 rssi
