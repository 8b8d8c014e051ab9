# The in-hand scene's object and goal (sim_hand_node with ~scene), published
# each control step on `object_state` and returned by reset, step and set_goal.
# World frame (header.frame_id; z up, the palm facing +z), metres.
std_msgs/Header header              # stamp: the same as the HandState of the same step
string task                         # target2 | reorient8 | reorient100
string variant                      # this episode's object variant
string object_type                  # MuJoCo geom type: ellipsoid | box | cylinder | capsule
float64[] object_size               # MuJoCo geom size: half axes (ellipsoid, box) or radius, half length (cylinder, capsule)
geometry_msgs/Point position        # the object's centre
geometry_msgs/Quaternion orientation
geometry_msgs/Vector3 axis          # the object's unit z axis (the state's object axis)
geometry_msgs/Point goal_position   # eps_ball, the position goal
geometry_msgs/Quaternion goal_orientation
geometry_msgs/Vector3 goal_axis     # the goal orientation's z axis
float64 position_error              # |position - goal_position|
float64 cos                         # cos(axis, goal_axis)
bool solved                         # cos > success cos (0.95) and not dropped
bool dropped                        # position_error > drop distance (0.075 m): ends the episode
float64 reward                      # -|dpos| + cos - 5 dropped (the paper's)
int32 step                          # steps taken in this episode
int32 max_steps                     # the episode's length (50)
bool done                           # dropped or max_steps reached: steps are refused until reset
float64[] state                     # the 21-d task state: THtip IFtip MFtip RFtip LFtip, object position, axis (world)
