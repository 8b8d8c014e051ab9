# The state a hand node publishes each control step: the internal model's
# state (fingertip positions in the hand frame) plus the joints, stamped.
std_msgs/Header header          # frame_id: the hand frame; stamp: sim time (lockstep) or wall time
string hand                     # the hand's name: robotiq, allegro, shadow, myohand, xhand
geometry_msgs/Point[] fingertips # metres, in the order of get_info's fingertip_names
string[] joint_names
float64[] joint_positions       # radians
float64[] action                # the normalised action in [-1, 1] being held
