// A SAC training run that survives being killed: one directory holds the
// checkpoint (agent, replay buffer, counters) and the learning curve. Run
// again, it continues from the last checkpoint (taken at an episode boundary
// after every evaluation), not bit-identically: the policy's sampling noise
// restarts its stream.
#pragma once
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "modex/rl/env.h"
#include "modex/rl/sac.h"

namespace modex::rl {

struct SacRunConfig {
  long total_steps = 100000;   // environment steps (= transitions) to train on
  long eval_every = 10000;     // a point of the learning curve and a checkpoint
  std::string run_dir;         // created if missing
  std::uint64_t seed = 0;      // episode seeds: seed * 1000003 + episode
  double log_every_s = 30;     // a progress line at most this often
};

struct CurvePoint {
  long steps = 0;
  long episodes = 0;
  double success_rate = 0;        // % of the evaluation episodes
  double error_cm = 0;            // their mean final reach error
  double train_success_rate = 0;  // % of the training episodes since the last point
  double train_return = 0;        // their mean return
  double entropy_coef = 0;
  double critic_loss = 0;
  double seconds = 0;             // training wall time so far (resumes add up)
};

// Evaluation of the current agent (deterministic actions); fills success_rate and error_cm.
using CurveEval = std::function<void(SacAgent& agent, CurvePoint* point)>;

struct SacRunResult {
  std::vector<CurvePoint> curve;
  bool finished = false;  // total_steps reached (false: stopped)
  bool resumed = false;
};

SacRunResult runSac(RlEnv& env, SacAgent& agent, const SacRunConfig& config, const CurveEval& eval,
                    const std::function<void(const std::string&)>& log = nullptr,
                    const std::atomic<bool>* stop = nullptr);

// <run_dir>/curve.csv, written after every point.
std::string curveCsvHeader();
std::string curveCsvRow(const CurvePoint& p);

}  // namespace modex::rl
