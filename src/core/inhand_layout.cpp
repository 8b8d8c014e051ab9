#include "modex/core/inhand_layout.h"

#include "modex/core/error.h"
#include "modex/core/rotation_task.h"

namespace modex {

const std::vector<std::string>& inhandLayoutHands() {
  static const std::vector<std::string> hands = {"myohand", "xhand", "xhand_tilt", "xhand_full"};
  return hands;
}

const InHandLayout& inhandLayout(const std::string& hand) {
  static const InHandLayout myohand{"myohand", 15, 6, 39, 15, 3, 18, 3, "fingertips"};
  static const InHandLayout xhand{"xhand", kRotationHandDim, 4, 12, 12, 2, 14, 2, "joints"};
  // the XHAND's richer object states (rotation_data.h): the paper's four, then the tilt ...
  static const InHandLayout xhand_tilt{"xhand_tilt", kRotationHandDim, 6, 12, 12, 2, 14, 2, "joints"};
  // ... then the object's height, its velocities and the joints' (the simulator's Markov state)
  static const InHandLayout xhand_full{"xhand_full", kRotationHandDim, 25, 12, 12, 2, 14, 2, "joints"};
  for (const InHandLayout* l : {&myohand, &xhand, &xhand_tilt, &xhand_full}) {
    if (hand == l->hand) return *l;
  }
  std::string known;
  for (const auto& h : inhandLayoutHands()) known += (known.empty() ? "" : ", ") + h;
  throw Error("no in-hand state layout for the hand '" + hand + "' (known: " + known + ")");
}

}  // namespace modex
