// Where the parts of an in-hand state lie, per hand: the state is always
// [hand part, object part], the hand part being what that hand's pretrained
// hand model predicts. One place for these facts: the learner, the planner's
// fast rollout, the costs and the nodes read them from here. ROS-free.
//   myohand: 15 world fingertip coordinates (m) + object position (3, m) and
//            unit z axis (3); 39 muscles (the paper's simulated tasks)
//   xhand:   12 joint positions (rad) + the tag tracker's object state, image
//            position u, v (fractions of the image) and yaw as cos, sin (4);
//            12 joint targets (the paper's real-world rotation: "the hand state
//            is represented by joint positions")
//   xhand_tilt, xhand_full: the XHAND with richer object states (rotation_data.h):
//            + the object's z axis' world x, y (6 object values), and + its height,
//            velocities and the joints' velocities (25): what the paper's state leaves out
#pragma once
#include <string>
#include <vector>

namespace modex {

struct InHandLayout {
  std::string hand;
  int hand_dim = 0, object_dim = 0, action_dim = 0;
  int position_begin = 0, position_dim = 0;        // the object's position in the state
  int orientation_begin = 0, orientation_dim = 0;  // its orientation (unit axis, or cos/sin yaw)
  std::string hand_state;                          // "fingertips" | "joints": what the hand part is
  int stateDim() const { return hand_dim + object_dim; }
};

// The layouts in-hand models exist for (myohand, xhand, xhand_tilt, xhand_full).
const std::vector<std::string>& inhandLayoutHands();
// Unknown hand: modex::Error listing the known ones.
const InHandLayout& inhandLayout(const std::string& hand);

}  // namespace modex
