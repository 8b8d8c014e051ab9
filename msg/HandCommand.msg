# A normalised action for a hand: one value in [-1, 1] per actuator, in the
# order of get_info's actuator_names. Wrong lengths and non-finite values are refused.
std_msgs/Header header
float64[] action
