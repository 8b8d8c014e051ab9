// A hand's facts, read from its YAML (config/hands/<name>.yaml): the single
// place that says what the hand is. Everything else (sim, nodes, tools) reads
// dims and names from here and checks them against the model files.
#pragma once
#include <string>
#include <vector>

namespace modex {

// The paper's two settings of the reach study.
enum class Setting { kQuasiStatic, kSequential };
Setting parseSetting(const std::string& name);  // "quasi_static" | "sequential"
std::string settingName(Setting setting);

// How a normalised action a in [-1, 1] becomes an actuator control.
enum class ActionMap {
  kLinear,           // ctrl = lo + (a + 1) / 2 * (hi - lo), the actuator's ctrlrange
  kMyosuiteSigmoid,  // activation = 1 / (1 + exp(-5 (a - 0.5))), as MyoSuite does
};

struct HandDescription {
  std::string name;
  std::string description;
  std::string yaml_path;   // absolute
  std::string yaml_text;   // the file as read, for get_info
  std::string mjcf_path;   // absolute
  std::string urdf_path;   // absolute
  std::string hand_frame;  // body whose frame fingertip states are expressed in
  int state_dim = 0;
  int action_dim = 0;
  int joint_dim = 0;
  std::vector<std::string> actuators;
  std::vector<std::string> fingertips;
  std::vector<std::string> finger_labels;
  ActionMap action_map = ActionMap::kLinear;
  int skip_frames_quasi_static = 0;
  int skip_frames_sequential = 0;
  double success_threshold_m = 0;

  int skipFrames(Setting setting) const {
    return setting == Setting::kQuasiStatic ? skip_frames_quasi_static : skip_frames_sequential;
  }
};

// The package's root folder: $MODEX_ROOT if set, else the source tree it was built from.
std::string defaultPackageRoot();

// Names of the hands that have a YAML under <root>/config/hands, sorted.
std::vector<std::string> knownHands(const std::string& package_root = defaultPackageRoot());

// Loads <root>/config/hands/<name>.yaml. Throws modex::Error naming the
// unknown hand (with the known ones), the file and field that is malformed,
// or the model file that is missing.
HandDescription loadHand(const std::string& name, const std::string& package_root = defaultPackageRoot());
HandDescription loadHandFile(const std::string& yaml_path, const std::string& package_root = defaultPackageRoot());

}  // namespace modex
