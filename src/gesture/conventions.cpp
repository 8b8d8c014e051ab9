#include "modex/gesture/conventions.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <set>

#include "modex/core/error.h"

namespace modex::gesture {

GestureConventions loadConventions(const HandDescription& hand) {
  const std::string where = hand.yaml_path + " (gesture)";
  YAML::Node g;
  try {
    g = YAML::Load(hand.yaml_text)["gesture"];
  } catch (const YAML::Exception& e) {
    throw Error(hand.yaml_path + ": malformed YAML: " + e.msg);
  }
  if (!g || !g.IsMap()) {
    throw Error("hand '" + hand.name + "' has no 'gesture' section in " + hand.yaml_path +
                ": it has no gesture conventions, so no gestures");
  }
  GestureConventions c;
  c.hand = hand.name;
  auto text = [&](const char* key) {
    if (!g[key] || !g[key].IsScalar()) throw Error(where + ": missing text field '" + key + "'");
    return g[key].as<std::string>();
  };
  c.indices = text("indices");
  c.frame = text("frame");
  c.straight = text("straight");
  c.curled = text("curled");
  try {
    c.finger_order = g["finger_order"].as<std::vector<int>>();
    c.finger_bases = g["finger_bases"].as<std::vector<std::string>>();
  } catch (const YAML::Exception& e) {
    throw Error(where + ": 'finger_order' (integers) and 'finger_bases' (body names) are required: " + e.msg);
  }
  const int fingers = static_cast<int>(hand.fingertips.size());
  if (static_cast<int>(c.finger_order.size()) != fingers) {
    throw Error(where + ": 'finger_order' has " + std::to_string(c.finger_order.size()) + " entries; the hand has " +
                std::to_string(fingers) + " fingertips");
  }
  std::set<int> seen(c.finger_order.begin(), c.finger_order.end());
  if (static_cast<int>(seen.size()) != fingers || *seen.begin() != 0 || *seen.rbegin() != fingers - 1) {
    throw Error(where + ": 'finger_order' must be a permutation of 0.." + std::to_string(fingers - 1));
  }
  if (static_cast<int>(c.finger_bases.size()) != fingers) {
    throw Error(where + ": 'finger_bases' needs one body per fingertip (" + std::to_string(fingers) + ")");
  }
  for (int i : c.finger_order) c.labels.push_back(hand.finger_labels[i]);
  return c;
}

int gestureIndex(const GestureConventions& c, const std::string& label) {
  const auto it = std::find(c.labels.begin(), c.labels.end(), label);
  if (it == c.labels.end()) {
    std::string known;
    for (const auto& l : c.labels) known += (known.empty() ? "" : ", ") + l;
    throw Error("hand '" + c.hand + "' has no finger '" + label + "' (its fingers: " + known + ")");
  }
  return static_cast<int>(it - c.labels.begin());
}

}  // namespace modex::gesture
