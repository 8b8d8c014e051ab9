# One exploration transition, self-describing: a bag of these is a data set.
std_msgs/Header header
string hand          # robotiq, allegro, shadow, myohand, xhand
string setting       # quasi_static | sequential
int32 episode
int32 step           # within the episode, from 0
float32[] state      # fingertip positions before the action, hand frame, metres (3 per fingertip)
float32[] action     # the normalised action held, in [-1, 1]
float32[] next_state # fingertip positions after it
