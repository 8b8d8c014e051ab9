#include "modex/core/threads.h"

#include <cmath>
#include <sstream>
#include <thread>

#include "modex/core/error.h"

namespace modex {

int hardwareThreads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

int maxThreadCount() { return 4 * hardwareThreads(); }

int checkedThreadCount(double threads, const std::string& what) {
  const int limit = maxThreadCount();
  if (!std::isfinite(threads) || threads != std::floor(threads) || threads < 1 || threads > limit) {
    std::ostringstream shown;
    shown << threads;
    throw Error(what + " must be a whole number in [1, " + std::to_string(limit) + "] (4 x this machine's " +
                std::to_string(hardwareThreads()) + " cores), got " + shown.str());
  }
  return static_cast<int>(threads);
}

}  // namespace modex
