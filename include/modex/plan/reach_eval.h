// The fingertip reach experiment (the paper's Table 1), in-process.
// Episodes: reset the simulated hand (seeded), settle, then MPC toward a
// target fingertip configuration drawn from held-out exploration states
// (reachable by construction). Success: the mean fingertip distance below the
// hand's threshold.
#pragma once
#include <functional>

#include "modex/core/dataset.h"
#include "modex/plan/reach_planner.h"

namespace modex::plan {

struct ReachEpisode {
  bool success = false;
  int steps = 0;
  double error_m = 0;          // mean over fingertips of fingertip-target distance
  double authors_error_m = 0;  // ||concatenated error|| / 5, as the authors' code
  double ms_per_step = 0;
  std::vector<bool> success_stricter;  // one per ReachEvalConfig::stricter fraction
  std::vector<double> start_qpos, final_qpos;  // with ReachEvalConfig::keep_poses: the hand's first and last pose
};

struct ReachSummary {
  int episodes = 0;
  double success_rate = 0;        // %
  double reach_error_cm = 0;      // mean over episodes of error_m, in cm
  double authors_error_cm = 0;
  double ms_per_step = 0;         // median over all planning steps
  long planning_samples = 0;      // per planning step
  std::vector<ReachEpisode> per_episode;
  std::vector<double> stricter;                // the fractions of the hand's threshold ...
  std::vector<double> success_rate_stricter;   // ... and the success rate (%) below each
};

// Success rate, mean errors and median step time of `s.per_episode` (and the stricter rates).
void summarise(ReachSummary* s, std::vector<double> step_ms);

struct ActuatorFault {
  int actuator = 0;  // index into the hand's actuators
  FaultKind kind = FaultKind::kNone;
  double scale = 1.0;  // fatigue: the command's factor
};

struct ReachEvalConfig {
  int episodes = 100;
  int max_steps = 0;     // 0: 1 quasi-static (single step), 50 sequential (an exploration episode)
  std::uint64_t seed = 0;
  std::vector<ActuatorFault> faults;  // on the simulated hand for every episode (the adaptation study)
  // Fractions (< 1) of the hand's threshold to report success at too (the stricter tables). An
  // episode then runs on until the strictest is met; the threshold's own figures are read where it
  // was first met, where the episode would have stopped (the trajectory up to there is the same).
  std::vector<double> stricter;
  bool keep_poses = false;  // keep each episode's first and last qpos (pictures: scripts/render_reach.sh)
};

// Targets: `count` next states picked (seeded) from held-out exploration data.
std::vector<torch::Tensor> drawTargets(const TransitionSet& held_out, int count, std::uint64_t seed);

// The start of every episode: the reset pose (sequential, as exploration
// episodes start) or the pose settled under the zero action (quasi-static).
void startEpisode(SimHand& hand, Setting setting, std::uint64_t seed);

ReachSummary evaluateReach(const HandDescription& hand, Setting setting, Method method, const PlannerConfig& config,
                           const ModelSet& models, const std::vector<torch::Tensor>& targets,
                           const ReachEvalConfig& eval,
                           const std::function<void(int done, int total)>& progress = nullptr);

}  // namespace modex::plan
