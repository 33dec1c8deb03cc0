# One channel impulse response of a UWB receiver (a DW1000 accumulator), per ranging exchange.
# stamp = reception time.
std_msgs/Header header
string anchor_id
string tag_id
# Seconds per tap (DW1000: 1 / (2 x 499.2 MHz)).
float64 sample_period
# The chip's own first-path index, taps (fractional); NaN when the chip gave none.
float64 first_path_index
# The accumulator, tap 0 first.
float64[] cir_real
float64[] cir_imag
