// How many threads a caller may ask for: the one limit that every thread-count option
// (planner, trainer, in-hand trainer, SAC, BLAS) is checked against.
#pragma once
#include <string>

namespace modex {

int hardwareThreads();  // std::thread::hardware_concurrency(), at least 1
int maxThreadCount();   // 4 x hardwareThreads(): more is a typo, not a plan
// Returns `threads` when it is a whole number in [1, maxThreadCount()]; otherwise throws
// modex::Error "<what> must be a whole number in [1, N] (4 x this machine's C cores), got X".
int checkedThreadCount(double threads, const std::string& what);

}  // namespace modex
