#include "modex/gesture/script_cost.h"

#include <torch/csrc/jit/api/compilation_unit.h>
#include <torch/jit.h>

#include <chrono>

#include "modex/core/error.h"

namespace modex::gesture {
namespace {

std::string firstLines(const std::string& s) {
  // TorchScript errors are long; the first eight lines say what and where
  std::string out;
  int lines = 0;
  for (char c : s) {
    if (c == '\n' && ++lines == 8) break;
    out += c;
  }
  return out;
}

}  // namespace

ScriptCost::ScriptCost(const std::string& source, const GestureConventions& conventions,
                       const torch::Tensor& reference, const ScriptLimits& limits)
    : conventions_(conventions) {
  SourceRules rules;
  rules.hand = conventions.hand;
  source_ = checkCostSource(source, rules);
  try {
    unit_ = torch::jit::compile(source_.compilable);
  } catch (const std::exception& e) {
    throw Error("the cost function does not compile as TorchScript: " + firstLines(e.what()));
  }
  order_ = torch::tensor(std::vector<int64_t>(conventions.finger_order.begin(), conventions.finger_order.end()));
  const int64_t fingers = static_cast<int64_t>(conventions.finger_order.size());
  if (reference.numel() != fingers * 3) {
    throw Error("the reference state has " + std::to_string(reference.numel()) + " values; the hand has " +
                std::to_string(fingers) + " fingertips");
  }
  // the probe: a planner-sized batch of hand-like states, 3 cm around the reference
  torch::NoGradGuard no_grad;
  const torch::Tensor probe =
      reference.reshape({1, fingers * 3}).to(torch::kFloat32) + 0.03 * torch::randn({limits.probe_samples, fingers * 3});
  evaluate(probe.unsqueeze(1), torch::Tensor());  // warm-up: the first call also optimises the graph
  const auto t0 = std::chrono::steady_clock::now();
  evaluate(probe.unsqueeze(1), torch::Tensor());
  probe_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (probe_ms_ > limits.max_probe_ms) {
    throw Error("the cost function is too slow: " + std::to_string(static_cast<int>(probe_ms_)) + " ms for " +
                std::to_string(limits.probe_samples) + " samples (limit " +
                std::to_string(static_cast<int>(limits.max_probe_ms)) + " ms)");
  }
}

ScriptCost::~ScriptCost() = default;

torch::Tensor ScriptCost::evaluate(const torch::Tensor& trajectory, const torch::Tensor&) {
  // quasi-static gestures: the cost of where the hand ends up
  const int64_t n = trajectory.size(0), fingers = order_.size(0);
  const torch::Tensor tips =
      trajectory.select(1, trajectory.size(1) - 1).reshape({n, fingers, 3}).index_select(1, order_).contiguous();
  c10::IValue out;
  try {
    out = unit_->run_method(source_.function_name, tips);
  } catch (const std::exception& e) {
    throw Error("the cost function failed when run: " + firstLines(e.what()));
  }
  if (!out.isTensor()) throw Error("the cost function returned a " + out.tagKind() + ", not a tensor");
  torch::Tensor costs = out.toTensor();
  if (costs.dim() == 2 && costs.size(1) == 1) costs = costs.squeeze(1);
  if (costs.dim() != 1 || costs.size(0) != n) {
    std::string shape;
    for (auto d : costs.sizes()) shape += (shape.empty() ? "" : ", ") + std::to_string(d);
    throw Error("the cost function returned shape [" + shape + "]; expected one cost per sample, [" +
                std::to_string(n) + "]");
  }
  costs = costs.to(torch::kFloat32);
  const int64_t bad = (~torch::isfinite(costs)).sum().item<int64_t>();
  if (bad > 0) {
    throw Error("the cost function returned " + std::to_string(bad) + " non-finite costs of " + std::to_string(n) +
                " (NaN or infinity)");
  }
  return costs;
}

torch::Tensor ScriptCost::ofStates(const torch::Tensor& states) {
  const torch::Tensor s = states.dim() == 1 ? states.unsqueeze(0) : states;
  const torch::Tensor c = evaluate(s.to(torch::kFloat32).unsqueeze(1), torch::Tensor());
  return states.dim() == 1 ? c[0] : c;
}

}  // namespace modex::gesture
