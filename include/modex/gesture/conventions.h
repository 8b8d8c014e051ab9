// How a hand's gesture cost functions see it: the `gesture:` section of the
// hand's YAML (config/hands/<hand>.yaml), the single source of these facts.
// The prompt quotes it; the cost receives fingertips in its index order.
#pragma once
#include <string>
#include <vector>

#include "modex/core/hand_description.h"

namespace modex::gesture {

struct GestureConventions {
  std::string hand;
  // gesture index i -> index into the hand's fingertips (the state's order)
  std::vector<int> finger_order;
  std::vector<std::string> labels;  // finger label of each gesture index
  std::string indices;   // as the prompt and docstrings say it: "0-thumb, 1-ring finger&little finger, ..."
  std::string frame;     // what x, y, z of fingertip_position are
  std::string straight;  // which direction means a straight (extended) finger
  std::string curled;    // which direction means curled towards the palm
  // the body at the base of each finger (fingertips order), for the extension checks
  std::vector<std::string> finger_bases;
};

// Reads the hand's `gesture:` section. Throws modex::Error naming the hand and
// the field when it is missing or wrong (a hand without one, such as the
// Robotiq gripper, has no gestures).
GestureConventions loadConventions(const HandDescription& hand);

// The gesture index of a finger label ("thumb", "index", ...); throws when the hand has none.
int gestureIndex(const GestureConventions& c, const std::string& label);

}  // namespace modex::gesture
