// Realising a gesture with the quasi-static internal model: CEM through the
// forward model on the gesture's cost, then (bidirectional, the MoDex way)
// the inverse model proposes the action for the best predicted pose and a
// second CEM refines from that prior; inside MPC on a hand.
#pragma once
#include <atomic>
#include <functional>

#include "modex/gesture/check.h"
#include "modex/gesture/script_cost.h"
#include "modex/plan/reach_planner.h"

namespace modex::gesture {

struct GestureConfig {
  plan::PlannerConfig planner;  // quasi-static Table 2 values, with more CEM iterations (see defaults)
  int mpc_steps = 3;            // plan, hold, observe, replan
  // offset-free MPC: after each step, the model's error on the executed action
  // (observed - predicted fingertips) is added to the next step's predictions
  bool correct_offset = true;
  bool bidirectional = true;    // use the inverse model when there is one
  // After the last step, when an earlier step's observed pose had the lower cost,
  // execute that step's action once more: a quasi-static hand returns close to the
  // pose it held then, while the model's errors can make later replans worse.
  bool return_to_best = true;
  static GestureConfig defaults(const std::string& hand);
};

struct GestureResult {
  torch::Tensor action;          // [A], the last action executed
  torch::Tensor predicted;       // [S], the forward model's prediction for it
  torch::Tensor final_state;     // [S], observed at the end
  double predicted_cost = 0;
  double final_cost = 0;         // the cost function on the observed state
  int steps = 0;
  bool returned_to_best = false;  // the last step re-executed an earlier, better action
  bool stopped = false;
  std::vector<double> step_ms;
};

class GesturePlanner {
 public:
  // Needs a quasi-static forward model of this hand; the inverse model is optional.
  GesturePlanner(const HandDescription& hand, const plan::ModelSet& models, const GestureConfig& config);
  // offset [S]: added to every predicted state before the cost sees it (undefined: none)
  plan::PlanResult plan(const torch::Tensor& state, ScriptCost& cost, const torch::Tensor& offset = {});
  // Throws modex::Error (and executes nothing more) when a plan or the cost is not finite.
  GestureResult realise(plan::HandEnvironment& env, ScriptCost& cost, const std::atomic<bool>* stop = nullptr,
                        const std::function<void(const plan::PlanResult&)>& on_plan = nullptr);

 private:
  HandDescription hand_;
  plan::ModelSet models_;
  GestureConfig config_;
  std::unique_ptr<plan::LearnedDynamics> dynamics_;
  std::unique_ptr<plan::CemOptimizer> cem_;
};

// One library gesture on a simulated hand: reset (seed), realise with the
// planner, then the gesture's geometric check on the pose reached (when it has one).
struct GestureTrial {
  std::string name;
  bool passed = false;  // false too when the gesture has no check
  CheckOutcome check;
  GestureResult result;
  std::vector<double> final_qpos;  // the simulated hand's pose at the end (pictures: scripts/render_gestures.sh)
};
// A gesture that is not trusted() (saved from an LLM or a request) runs in
// `sandbox`; without one it is refused.
GestureTrial tryGestureInSim(const std::shared_ptr<const SimModel>& sim, GesturePlanner& planner,
                             const GestureConventions& conventions, const LibraryGesture& gesture, std::uint64_t seed,
                             CostSandbox* sandbox = nullptr);

}  // namespace modex::gesture
