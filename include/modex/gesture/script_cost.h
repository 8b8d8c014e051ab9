// A gesture cost compiled at run time with TorchScript (no Python), checked
// before it runs and after every call, and used by the planner as a Cost.
#pragma once
#include <torch/torch.h>

#include <memory>
#include <string>

#include "modex/gesture/conventions.h"
#include "modex/gesture/cost_source.h"
#include "modex/plan/planner.h"

namespace torch::jit {
struct CompilationUnit;
}

namespace modex::gesture {

struct ScriptLimits {
  int probe_samples = 400;        // a planner-sized batch, evaluated once when compiling
  double max_probe_ms = 250.0;    // bounded run time: slower than this on the probe is refused
};

class ScriptCost : public plan::Cost {
 public:
  // Checks (checkCostSource), compiles, and runs the function once on a probe
  // batch around `reference` (fingertips [S] in the hand frame): it must give
  // one finite cost per sample, within the time limit. Throws modex::Error
  // saying what was wrong; nothing of a refused function ever runs on a plan.
  ScriptCost(const std::string& source, const GestureConventions& conventions, const torch::Tensor& reference,
             const ScriptLimits& limits = {});
  ~ScriptCost() override;

  // trajectory [N, H, S] -> the function on the final states, as [N, fingers, 3]
  // in the hand's gesture index order. Throws modex::Error on a wrong shape or
  // a non-finite cost: the plan is then abandoned and the hand does not move.
  torch::Tensor evaluate(const torch::Tensor& trajectory, const torch::Tensor& actions) override;
  // fingertips [S] (or [N, S]) -> cost(s)
  torch::Tensor ofStates(const torch::Tensor& states);

  const CheckedSource& source() const { return source_; }
  double probeMs() const { return probe_ms_; }

 private:
  CheckedSource source_;
  GestureConventions conventions_;
  torch::Tensor order_;  // gesture index -> fingertip index
  std::shared_ptr<torch::jit::CompilationUnit> unit_;
  double probe_ms_ = 0;
};

}  // namespace modex::gesture
