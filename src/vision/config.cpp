// YAML -> TrackerConfig, with errors that name the field at fault.
#include "modex/vision/config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "modex/core/error.h"
#include "modex/vision/detector.h"

namespace modex::vision {
namespace {

template <typename T>
T scalar(const YAML::Node& node, const std::string& where, const char* expected) {
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    throw Error(where + ": expected " + expected);
  }
}

template <typename T>
T optional(const YAML::Node& map, const char* key, T fallback, const std::string& where, const char* expected) {
  const YAML::Node n = map[key];
  if (!n) return fallback;
  return scalar<T>(n, where + "." + key, expected);
}

std::vector<double> numbers(const YAML::Node& node, size_t n, const std::string& where) {
  if (!node.IsSequence() || node.size() != n) {
    throw Error(where + ": expected a list of " + std::to_string(n) + " numbers");
  }
  std::vector<double> v;
  for (size_t i = 0; i < n; ++i) {
    v.push_back(scalar<double>(node[i], where + "[" + std::to_string(i) + "]", "a number"));
    if (!std::isfinite(v.back())) throw Error(where + "[" + std::to_string(i) + "]: not finite");
  }
  return v;
}

// position: [x, y, z] metres; orientation either rpy: [roll, pitch, yaw]
// radians (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll), as URDF) or
// quaternion: [x, y, z, w].
Eigen::Isometry3d parsePose(const YAML::Node& node, const std::string& where) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (node["position"]) {
    const auto p = numbers(node["position"], 3, where + ".position");
    T.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  if (node["rpy"] && node["quaternion"]) throw Error(where + ": give rpy or quaternion, not both");
  if (node["rpy"]) {
    const auto r = numbers(node["rpy"], 3, where + ".rpy");
    T.linear() = (Eigen::AngleAxisd(r[2], Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(r[1], Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(r[0], Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
  } else if (node["quaternion"]) {
    const auto q = numbers(node["quaternion"], 4, where + ".quaternion");
    Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
    if (quat.norm() < 1e-9) throw Error(where + ".quaternion: zero quaternion");
    T.linear() = quat.normalized().toRotationMatrix();
  }
  return T;
}

bool validName(const std::string& s) {
  if (s.empty()) return false;
  if (!std::isalpha(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

}  // namespace

void validate(const TrackerConfig& c) {
  const auto& d = c.detector;
  const auto fams = knownFamilies();
  if (std::find(fams.begin(), fams.end(), d.family) == fams.end()) {
    std::string list;
    for (const auto& f : fams) list += (list.empty() ? "" : ", ") + f;
    throw Error("family '" + d.family + "' is not known (expected one of " + list + ")");
  }
  if (!(d.decimation >= 1.0) || !std::isfinite(d.decimation)) throw Error("decimation must be >= 1");
  if (d.threads < 1 || d.threads > 64) throw Error("threads must be in [1, 64]");
  if (!std::isfinite(d.blur)) throw Error("blur must be finite");
  if (d.max_hamming < 0 || d.max_hamming > 3) throw Error("max_hamming must be in [0, 3]");
  if (!std::isfinite(d.decode_sharpening) || d.decode_sharpening < 0) throw Error("decode_sharpening must be >= 0");
  const int ncodes = familyLayout(d.family).ncodes;

  std::set<std::string> names;
  std::map<int, double> sizes;
  auto checkTag = [&](int id, double size, const std::string& where) {
    if (id < 0 || id >= ncodes) {
      throw Error(where + ".id: " + std::to_string(id) + " is not a " + d.family + " id (0.." + std::to_string(ncodes - 1) + ")");
    }
    if (!(size > 0.0) || !std::isfinite(size)) throw Error(where + ".size: must be > 0 (metres)");
    auto it = sizes.find(id);
    if (it != sizes.end() && std::abs(it->second - size) > 1e-12) {
      throw Error(where + ": tag " + std::to_string(id) + " has size " + std::to_string(size) + " here and " +
                  std::to_string(it->second) + " elsewhere (one printed tag has one size)");
    }
    sizes[id] = size;
  };
  auto checkName = [&](const std::string& name, const std::string& where) {
    if (!validName(name)) {
      throw Error(where + ".name: '" + name + "' is not a valid name (letters, digits, '_', starting with a letter)");
    }
    if (!names.insert(name).second) throw Error(where + ".name: '" + name + "' is used twice");
  };
  std::set<int> single_ids;
  for (size_t i = 0; i < c.tags.size(); ++i) {
    const std::string where = "tags[" + std::to_string(i) + "]";
    checkTag(c.tags[i].id, c.tags[i].size, where);
    checkName(c.tags[i].name, where);
    if (!single_ids.insert(c.tags[i].id).second) throw Error(where + ".id: tag " + std::to_string(c.tags[i].id) + " listed twice");
  }
  for (size_t b = 0; b < c.bundles.size(); ++b) {
    const std::string where = "bundles[" + std::to_string(b) + "]";
    checkName(c.bundles[b].name, where);
    if (c.bundles[b].tags.empty()) throw Error(where + ".tags: a bundle needs at least one tag");
    std::set<int> ids;
    for (size_t k = 0; k < c.bundles[b].tags.size(); ++k) {
      const auto& t = c.bundles[b].tags[k];
      const std::string w = where + ".tags[" + std::to_string(k) + "]";
      checkTag(t.id, t.size, w);
      if (!ids.insert(t.id).second) throw Error(w + ".id: tag " + std::to_string(t.id) + " twice in one bundle");
      if (!t.object_T_tag.matrix().allFinite()) throw Error(w + ": pose not finite");
    }
  }
  if (c.tags.empty() && c.bundles.empty()) throw Error("no tags and no bundles configured: nothing to track");
}

TrackerConfig parseTrackerConfig(const std::string& yaml_text) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw Error(std::string("tag config is not valid YAML: ") + e.what());
  }
  if (!root.IsMap()) throw Error("tag config: expected a map at the top level");
  TrackerConfig c;
  auto& d = c.detector;
  d.family = optional<std::string>(root, "family", d.family, "config", "a family name");
  d.decimation = optional<double>(root, "decimation", d.decimation, "config", "a number >= 1");
  d.threads = optional<int>(root, "threads", d.threads, "config", "an integer");
  d.blur = optional<double>(root, "blur", d.blur, "config", "a number");
  d.refine_edges = optional<bool>(root, "refine_edges", d.refine_edges, "config", "true or false");
  d.decode_sharpening = optional<double>(root, "decode_sharpening", d.decode_sharpening, "config", "a number");
  d.max_hamming = optional<int>(root, "max_hamming", d.max_hamming, "config", "an integer");
  d.min_decision_margin = optional<double>(root, "min_decision_margin", d.min_decision_margin, "config", "a number");
  static const std::set<std::string> kKeys = {"family", "decimation", "threads", "blur", "refine_edges",
                                              "decode_sharpening", "max_hamming", "min_decision_margin", "tags", "bundles",
                                              "objects"};  // objects: the simulated scenes' bodies (not the tracker's)
  for (const auto& kv : root) {
    const auto key = kv.first.as<std::string>();
    if (!kKeys.count(key)) throw Error("tag config: unknown key '" + key + "'");
  }
  if (const auto tags = root["tags"]) {
    if (!tags.IsSequence()) throw Error("tags: expected a list of {id, size, name}");
    for (size_t i = 0; i < tags.size(); ++i) {
      const std::string where = "tags[" + std::to_string(i) + "]";
      if (!tags[i]["id"] || !tags[i]["size"] || !tags[i]["name"]) throw Error(where + ": needs id, size and name");
      TagSpec t;
      t.id = scalar<int>(tags[i]["id"], where + ".id", "an integer");
      t.size = scalar<double>(tags[i]["size"], where + ".size", "a number (metres)");
      t.name = scalar<std::string>(tags[i]["name"], where + ".name", "a string");
      c.tags.push_back(t);
    }
  }
  if (const auto bundles = root["bundles"]) {
    if (!bundles.IsSequence()) throw Error("bundles: expected a list of {name, tags}");
    for (size_t b = 0; b < bundles.size(); ++b) {
      const std::string where = "bundles[" + std::to_string(b) + "]";
      if (!bundles[b]["name"] || !bundles[b]["tags"]) throw Error(where + ": needs name and tags");
      BundleSpec s;
      s.name = scalar<std::string>(bundles[b]["name"], where + ".name", "a string");
      const auto tags = bundles[b]["tags"];
      if (!tags.IsSequence()) throw Error(where + ".tags: expected a list of {id, size, position, rpy}");
      for (size_t k = 0; k < tags.size(); ++k) {
        const std::string w = where + ".tags[" + std::to_string(k) + "]";
        if (!tags[k]["id"] || !tags[k]["size"]) throw Error(w + ": needs id and size");
        BundleTagSpec t;
        t.id = scalar<int>(tags[k]["id"], w + ".id", "an integer");
        t.size = scalar<double>(tags[k]["size"], w + ".size", "a number (metres)");
        t.object_T_tag = parsePose(tags[k], w);
        s.tags.push_back(t);
      }
      c.bundles.push_back(s);
    }
  }
  validate(c);
  return c;
}

TrackerConfig loadTrackerConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot read tag config '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return parseTrackerConfig(ss.str());
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
}

}  // namespace modex::vision
