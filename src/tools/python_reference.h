// `--compare-python` of bench plan and bench train: the same computation in plain
// PyTorch (scripts/bench_python_reference.py, Debian's python3-torch), run as a child
// of this process right after the C++ measurement, its figure read from its output.
#pragma once
#include <cstdio>
#include <map>
#include <string>

#include "modex/core/error.h"
#include "modex/core/hand_description.h"

namespace modex::cli {

// Runs the reference for `what` (plan | train) with `options` (--key value) on `threads`
// torch threads and one OpenBLAS thread (both at N oversubscribe the cores: Debian's
// python3-torch spent 592 ms a MyoHand step so against 88 ms pinned, on a loaded machine) and
// returns the number after `key=` in its output. Throws modex::Error with the output when it fails.
inline double pythonReference(const std::string& what, const std::map<std::string, std::string>& options,
                              int threads, const std::string& key) {
  const std::string script = defaultPackageRoot() + "/scripts/bench_python_reference.py";
  std::string cmd = "OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=" + std::to_string(threads) +
                    " /usr/bin/python3 '" + script + "' " + what + " --threads " + std::to_string(threads);
  for (const auto& [k, v] : options) cmd += " --" + k + " " + v;
  cmd += " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) throw Error("could not run " + script);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int rc = pclose(p);
  const auto at = out.find(key + "=");
  if (rc != 0 || at == std::string::npos) {
    throw Error("the Python reference failed (" + cmd + "): " + out.substr(0, 600) +
                (out.find("No module named 'torch'") != std::string::npos ? " (install it: apt install python3-torch)"
                                                                          : ""));
  }
  return std::stod(out.substr(at + key.size() + 1));
}

}  // namespace modex::cli
