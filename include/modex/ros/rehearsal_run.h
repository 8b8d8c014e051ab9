// The bags of an XHAND rehearsal run (real_inhand_rehearsal_node's ~run_dir), named in one
// place: the rehearsal writes and trains on them, `modex train inhand --bags RUN` reads them.
#pragma once

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

namespace modex::ros_bridge {

// The run's bags whose names start with `prefix`, sorted.
inline std::vector<std::string> runBags(const std::string& run_dir, const std::string& prefix) {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(run_dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind(prefix, 0) == 0 && e.path().extension() == ".bag") out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// What the object model trains on: the exploration's object pairs (explore_NNNN, not the
// joint-only explore_hand_NNNN), then the online rollouts' (online_*, partial ones included).
inline std::vector<std::string> objectModelBags(const std::string& run_dir) {
  std::vector<std::string> out = runBags(run_dir, "explore_0");
  for (const auto& b : runBags(run_dir, "online_")) out.push_back(b);
  return out;
}

}  // namespace modex::ros_bridge
