// What planner_node's two in-hand services (~reorient, reorient_service.h; ~rotate,
// rotate_service.h) check and load the same way: a request's step and time limits,
// the learned in-hand model named by a parameter, and the CEM's parameters.
#pragma once
#include <ros/ros.h>

#include <cmath>
#include <memory>
#include <string>

#include "modex/core/error.h"
#include "modex/core/input_checks.h"
#include "modex/learn/inhand_model.h"
#include "modex/plan/inhand_planner.h"

namespace modex {

// max_steps 0 (`zero_means`) or 1..100000; timeout 0 (none) or a finite number of seconds up to 1e6.
inline void checkStepsAndTimeout(int max_steps, double timeout, const std::string& zero_means) {
  if (max_steps < 0 || max_steps > 100000) {
    throw Error("max_steps is " + std::to_string(max_steps) + " (expected 0 for " + zero_means + ", or 1..100000)");
  }
  if (!std::isfinite(timeout) || timeout < 0 || timeout > 1e6) {
    throw Error("timeout is " + number(timeout) + " s (expected 0 for none, or up to 1e6 s)");
  }
}

// The model file `param` names: read, and refused if its weights are not finite.
inline std::shared_ptr<learn::LearnedInHandModel> loadCheckedInHandModel(const std::string& path,
                                                                         const std::string& param) {
  checkInputFile(path, param, static_cast<std::uintmax_t>(1) << 30);
  auto model = std::make_shared<learn::LearnedInHandModel>(learn::loadLearnedInHandModel(path));
  for (const auto& p : model->net->parameters()) {
    if (!torch::isfinite(p).all().item<bool>()) {
      throw Error(param + " " + quotedValue(path) + " has weights that are not finite (a diverged training)");
    }
  }
  return model;
}

// The in-hand CEM with ~<prefix>_samples (default `samples`), ~<prefix>_horizon,
// ~<prefix>_iterations, ~<prefix>_warm_start (false) and ~<prefix>_variance (1), each held
// to its range.
inline plan::PlannerConfig inhandPlannerParams(const ros::NodeHandle& pnh, const std::string& prefix, int samples) {
  plan::PlannerConfig cfg = plan::inhandPlannerConfig();
  cfg.samples = pnh.param(prefix + "_samples", samples);
  cfg.horizon = pnh.param(prefix + "_horizon", cfg.horizon);
  cfg.iterations = pnh.param(prefix + "_iterations", cfg.iterations);
  // the authors replan from mean 0, variance 1 every step; warm start keeps the last plan, shifted
  cfg.warm_start = pnh.param(prefix + "_warm_start", cfg.warm_start);
  cfg.initial_variance = pnh.param(prefix + "_variance", cfg.initial_variance);
  if (!(cfg.initial_variance > 0 && cfg.initial_variance <= 4)) {
    throw Error("~" + prefix + "_variance must be in (0, 4] (actions are in [-1, 1]), got " +
                std::to_string(cfg.initial_variance));
  }
  if (cfg.samples < cfg.elites || cfg.samples > 1000000 || cfg.horizon < 1 || cfg.horizon > 1000 ||
      cfg.iterations < 1 || cfg.iterations > 10000) {
    throw Error("planner parameters out of range: ~" + prefix + "_samples " + std::to_string(cfg.samples) +
                " (20..1000000), ~" + prefix + "_horizon " + std::to_string(cfg.horizon) + " (1..1000), ~" + prefix +
                "_iterations " + std::to_string(cfg.iterations) + " (1..10000)");
  }
  return cfg;
}

}  // namespace modex
