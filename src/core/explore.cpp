#include "modex/core/explore.h"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>

#include "modex/core/error.h"

namespace modex {

void exploreEpisode(SimHand& hand, const ExploreConfig& cfg, std::int32_t episode, TransitionSet* out) {
  // each episode its own stream, so the data do not depend on the thread count
  hand.reset(cfg.seed * 1000003ULL + static_cast<std::uint64_t>(episode));
  const int steps = cfg.episode_length;
  Eigen::VectorXd s = hand.fingertips(), s2;
  Eigen::VectorXf sf, af, s2f;
  if (cfg.setting == Setting::kQuasiStatic) {
    // settle under a first random action, so a chain does not start from the straight reset pose
    hand.setAction(hand.randomAction());
    hand.controlStep(cfg.setting);
    s = hand.fingertips();
  }
  for (int t = 0; t < steps; ++t) {
    const Eigen::VectorXd a = hand.randomAction();
    hand.setAction(a);
    hand.controlStep(cfg.setting);
    hand.fingertips(&s2);
    sf = s.cast<float>();
    af = a.cast<float>();
    s2f = s2.cast<float>();
    out->add(episode, t, sf.data(), af.data(), s2f.data());
    s = s2;
  }
}

TransitionSet explore(std::shared_ptr<const SimModel> model, const ExploreConfig& cfg, const ProgressFn& progress) {
  if (cfg.transitions <= 0) throw Error("explore: transitions must be > 0");
  if (cfg.episode_length <= 0) throw Error("explore: episode_length must be > 0");
  const int episodes = (cfg.transitions + cfg.episode_length - 1) / cfg.episode_length;
  const int threads = std::max(1, std::min(cfg.threads, episodes));
  const auto& d = model->description();

  auto empty_set = [&] {
    TransitionSet t;
    t.hand = d.name;
    t.setting = cfg.setting;
    t.state_dim = d.state_dim;
    t.action_dim = d.action_dim;
    return t;
  };
  std::vector<std::vector<TransitionSet>> per_episode(threads);
  std::atomic<size_t> done{0};
  std::mutex progress_mutex;
  auto worker = [&](int w) {
    SimHand hand(model);
    for (int e = w; e < episodes; e += threads) {
      TransitionSet ep = empty_set();
      ep.reserve(cfg.episode_length);
      exploreEpisode(hand, cfg, e, &ep);
      per_episode[w].push_back(std::move(ep));
      const size_t now = done += cfg.episode_length;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress(std::min<size_t>(now, cfg.transitions), cfg.transitions);
      }
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < threads; ++w) pool.emplace_back(worker, w);
  worker(0);
  for (auto& t : pool) t.join();

  // episode order, independent of which thread ran what
  TransitionSet all = empty_set();
  all.reserve(static_cast<size_t>(episodes) * cfg.episode_length);
  for (int e = 0; e < episodes; ++e) {
    const TransitionSet& ep = per_episode[e % threads][e / threads];
    for (size_t i = 0; i < ep.size(); ++i) {
      all.add(ep.episodes[i], ep.steps[i], &ep.states[i * ep.state_dim], &ep.actions[i * ep.action_dim],
              &ep.next_states[i * ep.state_dim]);
    }
  }
  all.truncate(cfg.transitions);
  return all;
}

}  // namespace modex
