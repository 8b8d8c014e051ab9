#include "modex/core/hand_description.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "modex/core/error.h"

namespace fs = std::filesystem;

namespace modex {

Setting parseSetting(const std::string& name) {
  if (name == "quasi_static") return Setting::kQuasiStatic;
  if (name == "sequential") return Setting::kSequential;
  throw Error("unknown setting '" + name + "' (expected quasi_static or sequential)");
}

std::string settingName(Setting setting) {
  return setting == Setting::kQuasiStatic ? "quasi_static" : "sequential";
}

std::string defaultPackageRoot() {
  if (const char* env = std::getenv("MODEX_ROOT"); env && *env) return env;
  return MODEX_SOURCE_DIR;  // set by CMake
}

std::vector<std::string> knownHands(const std::string& package_root) {
  std::vector<std::string> names;
  const fs::path dir = fs::path(package_root) / "config" / "hands";
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.path().extension() == ".yaml") names.push_back(entry.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

namespace {

std::string joined(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

// Reads one field, turning yaml-cpp's terse errors into ones naming file and field.
template <typename T>
T field(const YAML::Node& node, const std::string& key, const std::string& file) {
  const YAML::Node value = node[key];
  if (!value) throw Error(file + ": missing field '" + key + "'");
  try {
    return value.as<T>();
  } catch (const YAML::Exception& e) {
    throw Error(file + ": field '" + key + "' has the wrong type (" + e.msg + ")");
  }
}

std::string existingFile(const std::string& root, const std::string& rel, const std::string& file,
                         const std::string& key) {
  const fs::path path = fs::path(rel).is_absolute() ? fs::path(rel) : fs::path(root) / rel;
  if (!fs::is_regular_file(path)) {
    throw Error(file + ": field '" + key + "' names a model file that does not exist: " + path.string());
  }
  return path.string();
}

}  // namespace

HandDescription loadHand(const std::string& name, const std::string& package_root) {
  const auto known = knownHands(package_root);
  if (std::find(known.begin(), known.end(), name) == known.end()) {
    throw Error("unknown hand '" + name + "'; known hands: " + (known.empty() ? "(none found)" : joined(known)));
  }
  return loadHandFile((fs::path(package_root) / "config" / "hands" / (name + ".yaml")).string(), package_root);
}

HandDescription loadHandFile(const std::string& yaml_path, const std::string& package_root) {
  std::ifstream in(yaml_path);
  if (!in) throw Error("cannot read hand description " + yaml_path);
  std::stringstream text;
  text << in.rdbuf();

  YAML::Node root;
  try {
    root = YAML::Load(text.str());
  } catch (const YAML::Exception& e) {
    throw Error(yaml_path + ": malformed YAML at line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (!root.IsMap()) throw Error(yaml_path + ": expected a mapping of fields at the top level");

  HandDescription d;
  d.yaml_path = fs::absolute(yaml_path).string();
  d.yaml_text = text.str();
  d.name = field<std::string>(root, "name", yaml_path);
  d.description = field<std::string>(root, "description", yaml_path);
  d.mjcf_path = existingFile(package_root, field<std::string>(root, "mjcf", yaml_path), yaml_path, "mjcf");
  d.urdf_path = existingFile(package_root, field<std::string>(root, "urdf", yaml_path), yaml_path, "urdf");
  d.hand_frame = field<std::string>(root, "hand_frame", yaml_path);

  const YAML::Node dims = root["dims"];
  if (!dims || !dims.IsMap()) throw Error(yaml_path + ": missing field 'dims' (a mapping of state, action, joints)");
  d.state_dim = field<int>(dims, "state", yaml_path + " dims");
  d.action_dim = field<int>(dims, "action", yaml_path + " dims");
  d.joint_dim = field<int>(dims, "joints", yaml_path + " dims");

  d.actuators = field<std::vector<std::string>>(root, "actuators", yaml_path);
  d.fingertips = field<std::vector<std::string>>(root, "fingertips", yaml_path);
  d.finger_labels = field<std::vector<std::string>>(root, "finger_labels", yaml_path);

  const auto map = field<std::string>(root, "action_map", yaml_path);
  if (map == "linear") {
    d.action_map = ActionMap::kLinear;
  } else if (map == "myosuite_sigmoid") {
    d.action_map = ActionMap::kMyosuiteSigmoid;
  } else {
    throw Error(yaml_path + ": field 'action_map' is '" + map + "' (expected linear or myosuite_sigmoid)");
  }

  const YAML::Node skip = root["skip_frames"];
  if (!skip || !skip.IsMap()) throw Error(yaml_path + ": missing field 'skip_frames' (quasi_static, sequential)");
  d.skip_frames_quasi_static = field<int>(skip, "quasi_static", yaml_path + " skip_frames");
  d.skip_frames_sequential = field<int>(skip, "sequential", yaml_path + " skip_frames");
  d.success_threshold_m = field<double>(root, "success_threshold_m", yaml_path);

  // Internal consistency: the YAML must agree with itself.
  auto require = [&](bool ok, const std::string& what) {
    if (!ok) throw Error(yaml_path + ": " + what);
  };
  require(d.action_dim > 0 && d.state_dim > 0 && d.joint_dim > 0, "field 'dims' must be positive");
  require(static_cast<int>(d.actuators.size()) == d.action_dim,
          "field 'actuators' lists " + std::to_string(d.actuators.size()) + " names but dims.action is " +
              std::to_string(d.action_dim));
  require(static_cast<int>(d.fingertips.size()) * 3 == d.state_dim,
          "field 'fingertips' lists " + std::to_string(d.fingertips.size()) + " sites but dims.state is " +
              std::to_string(d.state_dim) + " (3 per fingertip)");
  require(d.finger_labels.size() == d.fingertips.size(), "field 'finger_labels' must have one label per fingertip");
  require(d.skip_frames_quasi_static > 0 && d.skip_frames_sequential > 0, "field 'skip_frames' must be positive");
  require(d.success_threshold_m > 0, "field 'success_threshold_m' must be positive");
  return d;
}

}  // namespace modex
