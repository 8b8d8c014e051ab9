// Tiny argument reader for the modex tool: positional words and --key value pairs
// (and the keys of a resumable study's CSV rows).
#pragma once
#include <algorithm>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "modex/core/error.h"

namespace modex::cli {

// "a,b,,c" -> {"a", "b", "c"}
inline std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// The rows already in a study's CSV, each as its `columns` joined by '|' (rows with
// fewer fields are skipped): what a resumed study skips.
inline std::set<std::string> csvRowKeys(const std::string& csv, const std::vector<size_t>& columns) {
  std::set<std::string> keys;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // the header
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    if (f.size() <= *std::max_element(columns.begin(), columns.end())) continue;
    std::string key;
    for (size_t i = 0; i < columns.size(); ++i) key += (i ? "|" : "") + f[columns[i]];
    keys.insert(key);
  }
  return keys;
}

struct Args {
  std::vector<std::string> words;
  std::map<std::string, std::string> options;

  Args(int argc, char** argv, int first) {
    for (int i = first; i < argc; ++i) {
      std::string a = argv[i];
      if (a.rfind("--", 0) == 0) {
        const auto eq = a.find('=');
        if (eq != std::string::npos) {
          options[a.substr(2, eq - 2)] = a.substr(eq + 1);
        } else if (i + 1 < argc && std::string(argv[i + 1]).rfind("--", 0) != 0) {
          options[a.substr(2)] = argv[++i];
        } else {
          options[a.substr(2)] = "true";
        }
      } else {
        words.push_back(a);
      }
    }
  }
  std::string get(const std::string& key, const std::string& fallback) const {
    const auto it = options.find(key);
    return it == options.end() ? fallback : it->second;
  }
  // --key true|false; anything else refused, naming the option
  bool flag(const std::string& key, bool fallback) const {
    const std::string v = get(key, fallback ? "true" : "false");
    if (v != "true" && v != "false") throw Error("--" + key + " must be true or false, not '" + v + "'");
    return v == "true";
  }
  double number(const std::string& key, double fallback) const {
    const auto it = options.find(key);
    if (it == options.end()) return fallback;
    try {
      size_t used = 0;
      const double v = std::stod(it->second, &used);
      if (used != it->second.size()) throw std::invalid_argument("trailing");
      return v;
    } catch (const std::exception&) {
      throw Error("option --" + key + " expects a number, got '" + it->second + "'");
    }
  }
};

}  // namespace modex::cli
