#include "adaptation_monitor.h"

#include <diagnostic_msgs/DiagnosticArray.h>

#include <cstdlib>

#include "modex/AdaptationStatus.h"
#include "modex/core/error.h"

namespace modex {

namespace {

template <typename T>
T typedParam(ros::NodeHandle& pnh, const std::string& name, T fallback) {
  if (!pnh.hasParam(name)) return fallback;
  T v;
  if (!pnh.getParam(name, v)) throw Error("parameter ~" + name + " has the wrong type");
  return v;
}

std::string defaultOutputDir() {
  const char* ros_home = std::getenv("ROS_HOME");
  const char* home = std::getenv("HOME");
  return ros_home && *ros_home ? std::string(ros_home) + "/modex_adapted"
                               : std::string(home && *home ? home : "/tmp") + "/.ros/modex_adapted";
}

}  // namespace

AdaptationMonitor::AdaptationMonitor(ros::NodeHandle& pnh, const HandDescription& hand, Setting setting,
                                     const plan::ModelSet& models)
    : hardware_id_(hand.name) {
  plan::OnlineAdaptationConfig c;
  c.calibration_steps = typedParam(pnh, "adapt_calibration_steps", c.calibration_steps);
  c.threshold_m = typedParam(pnh, "adapt_threshold_m", c.threshold_m);
  c.threshold_factor = typedParam(pnh, "adapt_threshold_factor", c.threshold_factor);
  c.window = typedParam(pnh, "adapt_window", c.window);
  c.min_samples = typedParam(pnh, "adapt_min_samples", c.min_samples);
  c.refit_every = typedParam(pnh, "adapt_refit_every", c.refit_every);
  c.refine_until = typedParam(pnh, "adapt_refine_until", c.refine_until);
  c.epochs = typedParam(pnh, "adapt_epochs", c.epochs);
  c.learning_rate = typedParam(pnh, "adapt_learning_rate", c.learning_rate);
  c.adapt_inverse = typedParam(pnh, "adapt_inverse", c.adapt_inverse);
  c.output_dir = typedParam(pnh, "adapt_output_dir", defaultOutputDir());
  try {
    adapter_ = std::make_unique<plan::OnlineAdapter>(hand, setting, models, c);
  } catch (const Error& e) {
    throw Error(std::string(e.what()) + " (from the ~adapt_* parameters)");
  }
  status_pub_ = pnh.advertise<modex::AdaptationStatus>("adaptation", 50);
  diagnostics_pub_ = pnh.advertise<diagnostic_msgs::DiagnosticArray>("/diagnostics", 10);
  ROS_INFO("planner_node: online adaptation on: %s, window %d, fine-tunes of %d epochs after %d transitions, "
           "adapted models to %s",
           c.threshold_m > 0 ? ("threshold " + std::to_string(1000 * c.threshold_m) + " mm").c_str()
                             : ("threshold learned from the first " + std::to_string(c.calibration_steps) +
                                " steps (assumed healthy)").c_str(),
           c.window, c.epochs, c.min_samples, c.output_dir.c_str());
}

std::optional<plan::ModelSet> AdaptationMonitor::onStep(const torch::Tensor& state, const torch::Tensor& action,
                                                        const torch::Tensor& next_state, int episode) {
  plan::AdaptationStep s = adapter_->record(state, action, next_state, episode);
  std::optional<plan::ModelSet> swap;
  std::string message;
  if (s.fault_declared) {
    message = "fault: the forward model's residual " + std::to_string(1000 * s.smoothed_m) + " mm stayed above " +
              std::to_string(1000 * s.threshold_m) + " mm; collecting transitions to fine-tune";
    ROS_WARN("planner_node: %s (step %ld)", message.c_str(), s.step);
  }
  if (s.recovered) {
    message = "recovered: the adapted model predicts the hand again (residual " + std::to_string(1000 * s.smoothed_m) +
              " mm)";
    ROS_INFO("planner_node: %s", message.c_str());
  }
  if (std::optional<plan::AdaptationOutcome> o = adapter_->takeOutcome()) {
    message = o->message;
    if (o->accepted) {
      swap = o->models;
      ++s.swaps;  // from the next step on
      ROS_INFO("planner_node: adaptation: %s, fine-tuned on %ld transitions in %.1f s%s%s", o->message.c_str(),
               o->samples, o->seconds, o->files.empty() ? "" : "; written to ", o->files.empty() ? "" : o->files[0].c_str());
    } else {
      ROS_WARN("planner_node: adaptation: %s", o->message.c_str());
    }
  }
  publish(s, message);
  return swap;
}

void AdaptationMonitor::publish(const plan::AdaptationStep& s, const std::string& message) {
  modex::AdaptationStatus m;
  m.header.stamp = ros::Time::now();
  m.phase = plan::phaseName(s.phase);
  m.step = s.step;
  m.residual_m = s.residual_m;
  m.smoothed_m = s.smoothed_m;
  m.threshold_m = s.threshold_m;
  m.fault_declared = s.fault_declared;
  m.fine_tuning = s.fine_tuning;
  m.buffered = s.buffered;
  m.swaps = s.swaps;
  m.message = message;
  status_pub_.publish(m);
  if (!message.empty()) last_message_ = message;

  // diagnostics: on a change of phase at once, else at most twice a second
  const ros::WallTime now = ros::WallTime::now();
  if (s.phase == last_phase_ && message.empty() && (now - last_diagnostics_).toSec() < 0.5) return;
  last_phase_ = s.phase;
  last_diagnostics_ = now;
  diagnostic_msgs::DiagnosticStatus d;
  d.name = "planner: internal model";
  d.hardware_id = hardware_id_;
  const bool fault = s.phase == plan::AdaptationPhase::kFault;
  d.level = fault ? diagnostic_msgs::DiagnosticStatus::WARN : diagnostic_msgs::DiagnosticStatus::OK;
  d.message = fault ? (s.fine_tuning ? "fault: adapting (fine-tuning)" : "fault: adapting (collecting transitions)")
                    : s.phase == plan::AdaptationPhase::kRecovered ? "recovered: adapted model in use"
                    : s.phase == plan::AdaptationPhase::kHealthy   ? "healthy: the model predicts the hand"
                                                                    : "calibrating the residual threshold";
  auto kv = [&](const std::string& k, const std::string& v) {
    diagnostic_msgs::KeyValue x;
    x.key = k;
    x.value = v;
    d.values.push_back(x);
  };
  kv("phase", plan::phaseName(s.phase));
  kv("residual_mm", std::to_string(1000 * s.smoothed_m));
  kv("threshold_mm", std::to_string(1000 * s.threshold_m));
  kv("buffered", std::to_string(s.buffered));
  kv("swaps", std::to_string(s.swaps));
  kv("steps", std::to_string(s.step));
  kv("last_event", last_message_);
  diagnostic_msgs::DiagnosticArray a;
  a.header.stamp = ros::Time::now();
  a.status.push_back(d);
  diagnostics_pub_.publish(a);
}

}  // namespace modex
