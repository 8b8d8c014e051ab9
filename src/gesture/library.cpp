#include "modex/gesture/library.h"

#include <fcntl.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "modex/core/error.h"
#include "modex/core/hand_description.h"

namespace modex::gesture {
namespace fs = std::filesystem;

std::string GestureCheck::describe() const {
  std::ostringstream s;
  s.precision(3);
  for (const auto& [a, b] : touch) s << a << "-" << b << " tips <= " << touch_max_m * 100 << " cm; ";
  auto list = [&](const char* what, const std::vector<std::string>& v, const char* cmp, double ratio) {
    if (v.empty()) return;
    s << what << " (extension " << cmp << " " << ratio << "):";
    for (const auto& f : v) s << " " << f;
    s << "; ";
  };
  list("extended", extended, ">=", extended_min_ratio);
  list("curled", curled, "<=", curled_max_ratio);
  std::string out = s.str();
  if (out.size() >= 2) out.resize(out.size() - 2);
  return out;
}

std::string checkedGestureName(const std::string& name) {
  static const std::regex ok("[a-z0-9_]{1,40}");
  if (!std::regex_match(name, ok)) {
    throw Error("gesture name '" + name + "' is not allowed (lowercase letters, digits and '_', 1-40 characters)");
  }
  return name;
}

std::string GestureLibrary::defaultPath(const std::string& hand) {
  return (fs::path(defaultPackageRoot()) / "config" / "gestures" / (hand + ".yaml")).string();
}

GestureLibrary GestureLibrary::load(const std::string& path, const std::string& hand) {
  GestureLibrary lib;
  lib.hand_ = hand;
  if (!fs::exists(path)) return lib;
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw Error(path + ": malformed YAML at line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (!root["hand"] || root["hand"].as<std::string>() != hand) {
    throw Error(path + ": field 'hand' must be '" + hand + "'");
  }
  const YAML::Node list = root["gestures"];
  if (!list || !list.IsSequence()) throw Error(path + ": field 'gestures' must be a list");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node n = list[i];
    const std::string where = path + " gestures[" + std::to_string(i) + "]";
    try {
      LibraryGesture g;
      g.name = checkedGestureName(n["name"].as<std::string>());
      g.description = n["description"] ? n["description"].as<std::string>() : g.name;
      g.origin = n["origin"] ? n["origin"].as<std::string>() : "";
      g.exemplar = n["exemplar"] ? n["exemplar"].as<bool>() : false;
      g.source = n["source"].as<std::string>();
      if (const YAML::Node c = n["check"]) {
        GestureCheck k;
        if (c["touch"]) {
          for (const auto& pair : c["touch"]) {
            const auto v = pair.as<std::vector<std::string>>();
            if (v.size() != 2) throw Error("check.touch entries are pairs of finger labels");
            k.touch.emplace_back(v[0], v[1]);
          }
        }
        if (c["touch_max_m"]) k.touch_max_m = c["touch_max_m"].as<double>();
        if (c["extended"]) k.extended = c["extended"].as<std::vector<std::string>>();
        if (c["curled"]) k.curled = c["curled"].as<std::vector<std::string>>();
        if (c["extended_min_ratio"]) k.extended_min_ratio = c["extended_min_ratio"].as<double>();
        if (c["curled_max_ratio"]) k.curled_max_ratio = c["curled_max_ratio"].as<double>();
        g.check = k;
      }
      if (lib.find(g.name)) throw Error("gesture '" + g.name + "' is listed twice");
      lib.gestures_.push_back(g);
    } catch (const YAML::Exception& e) {
      throw Error(where + ": " + e.msg + " (each entry needs name and source)");
    } catch (const Error& e) {
      throw Error(where + ": " + e.what());
    }
  }
  return lib;
}

const LibraryGesture* GestureLibrary::find(const std::string& name) const {
  for (const auto& g : gestures_) {
    if (g.name == name) return &g;
  }
  return nullptr;
}

std::vector<const LibraryGesture*> GestureLibrary::exemplars() const {
  std::vector<const LibraryGesture*> out;
  for (const auto& g : gestures_) {
    if (g.exemplar) out.push_back(&g);
  }
  return out;
}

void GestureLibrary::add(const LibraryGesture& gesture, bool replace) {
  checkedGestureName(gesture.name);
  for (auto& g : gestures_) {
    if (g.name == gesture.name) {
      if (!replace) throw Error("the library of '" + hand_ + "' already has a gesture '" + gesture.name + "'");
      g = gesture;
      return;
    }
  }
  gestures_.push_back(gesture);
}

void GestureLibrary::save(const std::string& path) const {
  YAML::Emitter out;
  out << YAML::Comment("Gesture library of the " + hand_ +
                       " hand: cost functions (TorchScript subset) and their geometric checks.");
  out << YAML::BeginMap << YAML::Key << "hand" << YAML::Value << hand_;
  out << YAML::Key << "gestures" << YAML::Value << YAML::BeginSeq;
  for (const auto& g : gestures_) {
    out << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << g.name;
    out << YAML::Key << "description" << YAML::Value << g.description;
    if (!g.origin.empty()) out << YAML::Key << "origin" << YAML::Value << g.origin;
    if (g.exemplar) out << YAML::Key << "exemplar" << YAML::Value << true;
    if (g.check) {
      const GestureCheck& c = *g.check;
      out << YAML::Key << "check" << YAML::Value << YAML::BeginMap;
      if (!c.touch.empty()) {
        out << YAML::Key << "touch" << YAML::Value << YAML::BeginSeq;
        for (const auto& [a, b] : c.touch) out << YAML::Flow << std::vector<std::string>{a, b};
        out << YAML::EndSeq << YAML::Key << "touch_max_m" << YAML::Value << c.touch_max_m;
      }
      if (!c.extended.empty()) out << YAML::Key << "extended" << YAML::Value << YAML::Flow << c.extended;
      if (!c.curled.empty()) out << YAML::Key << "curled" << YAML::Value << YAML::Flow << c.curled;
      out << YAML::EndMap;
    }
    out << YAML::Key << "source" << YAML::Value << YAML::Literal << g.source;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  if (!out.good()) throw Error("cannot write the gesture library: " + out.GetLastError());

  const fs::path target(path);
  if (target.has_parent_path()) fs::create_directories(target.parent_path());
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::trunc);
    f << out.c_str() << "\n";
    f.flush();
    if (!f) throw Error("cannot write " + tmp);
  }
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw Error("cannot replace " + path);
}

}  // namespace modex::gesture
