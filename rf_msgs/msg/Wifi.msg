# One frame of channel state information (CSI), field for field as WiROS.
# csi_real/csi_imag hold n_sub*n_rows*n_cols values in Fortran order of (n_sub, n_rows, n_cols):
# element sub + n_sub*rx + n_sub*n_rows*tx; fft-shifted (index 0 = most negative subcarrier).
std_msgs/Header header
uint8 ap_id
uint8[] txmac
uint8 chan
uint32 n_sub
uint8 n_rows
uint8 n_cols
uint8 bw
uint8 mcs
int32 rssi
uint32 fc
uint32 seq_num
float64[] csi_real
float64[] csi_imag
string rx_id
uint32 msg_id
