# Angle of arrival of one AP's signal, field for field as WiROS.
# aoa[0] is the direct-path bearing in radians, radio frame, counter-clockwise from +x.
# header.stamp is the instant the bearing describes (from the CSI stamps).
std_msgs/Header header
uint8 ap_id
uint8[] txmac
uint8 n_tx
uint8 n_rx
uint32 seq
int32[] rssi
float64[] aoa
