// Random exploration in the paper's two settings, in-process (the fast path
// for large simulated data sets; the explorer node does the same through ROS).
//   quasi_static: hold one uniform random action for the quasi-static skip
//                 frames; record start state, action, settled state. Samples
//                 chain (each starts where the last settled), in runs of
//                 `episode_length`.
//   sequential:   episodes of `episode_length` steps from the reset pose, each
//                 action held for the sequential skip frames.
#pragma once
#include <cstdint>
#include <functional>

#include "modex/core/dataset.h"
#include "modex/core/sim_hand.h"

namespace modex {

struct ExploreConfig {
  Setting setting = Setting::kSequential;
  int transitions = 1000;
  int episode_length = 50;
  std::uint64_t seed = 0;
  int threads = 2;
};

// Called now and then with (transitions done, total); may be called from worker threads, serialised.
using ProgressFn = std::function<void(size_t done, size_t total)>;

// Deterministic for a seed whatever the thread count: episode e draws from its own stream.
TransitionSet explore(std::shared_ptr<const SimModel> model, const ExploreConfig& config,
                      const ProgressFn& progress = nullptr);

// One episode on a given hand (used by explore and by tests).
void exploreEpisode(SimHand& hand, const ExploreConfig& config, std::int32_t episode, TransitionSet* out);

}  // namespace modex
