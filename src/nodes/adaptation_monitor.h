// planner_node's online adaptation (~adapt, off by default), the ROS side of
// plan::OnlineAdapter: it reads the ~adapt_* parameters, records each executed
// reach step, publishes the residual and phase on ~adaptation
// (modex/AdaptationStatus) and a diagnostic_msgs status on /diagnostics, and
// hands the node an adapted model set when a background fine-tune has passed
// its validation. Each swap and each refused fine-tune is logged.
//   ~adapt_calibration_steps (200)  ~adapt_threshold_m (0: learned)  ~adapt_threshold_factor (1.5)
//   ~adapt_window (10)  ~adapt_min_samples (100)  ~adapt_refit_every (100)  ~adapt_epochs (30)
//   ~adapt_learning_rate (1e-4)  ~adapt_inverse (true)
//   ~adapt_output_dir ($ROS_HOME/modex_adapted): adapted models, with their provenance
#pragma once
#include <ros/ros.h>

#include <memory>
#include <optional>

#include "modex/plan/online_adaptation.h"

namespace modex {

class AdaptationMonitor {
 public:
  // Parameters checked here: a bad one is refused naming it (modex::Error).
  AdaptationMonitor(ros::NodeHandle& pnh, const HandDescription& hand, Setting setting, const plan::ModelSet& models);
  // One executed step of reach `episode`. Returns the models to plan with from the
  // next step on when an adapted set was accepted; never waits for a fine-tune.
  std::optional<plan::ModelSet> onStep(const torch::Tensor& state, const torch::Tensor& action,
                                       const torch::Tensor& next_state, int episode);

 private:
  void publish(const plan::AdaptationStep& s, const std::string& message);

  std::unique_ptr<plan::OnlineAdapter> adapter_;
  ros::Publisher status_pub_, diagnostics_pub_;
  std::string hardware_id_;
  plan::AdaptationPhase last_phase_ = plan::AdaptationPhase::kCalibrating;
  ros::WallTime last_diagnostics_;
  std::string last_message_;
};

}  // namespace modex
