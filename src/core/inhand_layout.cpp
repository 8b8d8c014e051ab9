#include "modex/core/inhand_layout.h"

#include "modex/core/error.h"
#include "modex/core/rotation_task.h"

namespace modex {

const std::vector<std::string>& inhandLayoutHands() {
  static const std::vector<std::string> hands = {"myohand", "xhand"};
  return hands;
}

const InHandLayout& inhandLayout(const std::string& hand) {
  static const InHandLayout myohand{"myohand", 15, 6, 39, 15, 3, 18, 3, "fingertips"};
  static const InHandLayout xhand{"xhand", kRotationHandDim, 4, 12, 12, 2, 14, 2, "joints"};
  if (hand == "myohand") return myohand;
  if (hand == "xhand") return xhand;
  throw Error("no in-hand state layout for the hand '" + hand + "' (known: myohand, xhand)");
}

}  // namespace modex
