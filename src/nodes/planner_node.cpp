// planner_node: the internal-model planner behind ROS services.
//   ~plan  (modex/PlanReach)  one-shot plan from the hand's current state
//   ~reach (modex/Reach)      MPC until the hand's threshold, max steps, timeout or ~stop
//   ~gesture (modex/Gesture) a library gesture, a request in words (LLM at ~llm_url)
//                            or a cost function: planned with the quasi-static model, executed
//   ~reorient (modex/Reorient) in-hand MPC with the learned in-hand model (~inhand_model)
//                            against a hand serving an in-hand scene (reorient_service.h)
//   ~rotate (modex/Rotate)   the XHAND's real-world rotation about z: MPC through ~rotate_model
//                            on the joints and the tag tracker's object state (rotate_service.h)
//   ~stop  (std_srvs/Trigger) ends a running reach or reorientation after its current step, a gesture at once
//          (a running sandboxed evaluation is interrupted); the hand holds
// Cost functions from an LLM or a request's `source` are compiled and run only
// in the cost sandbox (modex_cost_sandbox, one helper process per planner,
// ~cost_sandbox names another executable); library gestures run in-process.
//   ~markers (visualization_msgs/MarkerArray): the target and the imagined best trajectory,
//                            or the gesture's predicted fingertips and its name
// It talks to any hand node through the hand interface (`hand` namespace by
// default): in lockstep it executes with `step`, otherwise it publishes
// `command` and waits for a fresh `state`. Models: ~forward_model and
// ~inverse_model (files), loaded on first use and again whenever the
// parameters change; each is checked against the hand's get_info.
// ~mode (sync | realtime, default sync): sync plans, executes one step (lockstep
// `step`, or `command` and a control period's wait) and plans again; realtime runs
// ~reach as MuJoCo MPC does (plan::reachRealtime): a control thread sends the latest
// plan's action every control period while the planner replans from the latest
// state as fast as it can, for a hand on its own clock (sim_hand_node ~mode
// realtime, a real hand); ~realtime (modex/RealtimeStatus) and /diagnostics report
// deadline misses, plan age and replans per second. States older than
// ~realtime_max_state_age (s, default 0.5) are never planned from.
// ~adapt (default false): online adaptation during ~reach (adaptation_monitor.h):
// each executed step's residual against the forward model, a fault declared when
// it stays above a threshold learned from healthy steps, fine-tunes in the
// background, adapted models swapped in between steps.
// ~threads (default: all cores): the planner's rollouts split the sample batch
// across this many threads, one GEMM stream each; torch and OpenBLAS are pinned
// to one thread so that the two do not oversubscribe the cores.
#include <ros/ros.h>
#include <std_srvs/Trigger.h>
#include <visualization_msgs/MarkerArray.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <mutex>

#include "modex/GetHandInfo.h"
#include "modex/Gesture.h"
#include "modex/HandCommand.h"
#include "modex/HandState.h"
#include "modex/PlanReach.h"
#include "modex/Reach.h"
#include "modex/StepHand.h"
#include "modex/core/error.h"
#include "modex/core/file_version.h"
#include "modex/core/input_checks.h"
#include "modex/gesture/gesture_planner.h"
#include "modex/gesture/llm_client.h"
#include "modex/plan/parallel.h"
#include "modex/plan/realtime_mpc.h"
#include "modex/plan/reach_planner.h"
#include "modex/RealtimeStatus.h"
#include <diagnostic_msgs/DiagnosticArray.h>
#include "modex/ros/conversions.h"
#include "adaptation_monitor.h"
#include "reorient_service.h"
#include "rotate_service.h"

namespace modex {

// The hand as MPC sees it, through topics and services.
class RosHand : public plan::HandEnvironment, public plan::RealtimeHand {
 public:
  RosHand(ros::NodeHandle& hand_nh, const modex::GetHandInfo::Response& info, Setting setting)
      : info_(info), setting_(setting) {
    state_sub_ = hand_nh.subscribe("state", 10, &RosHand::onState, this);
    command_pub_ = hand_nh.advertise<modex::HandCommand>("command", 10);
    step_client_ = hand_nh.serviceClient<modex::StepHand>("step");
  }

  void setSetting(Setting s) { setting_ = s; }

  // Real-time MPC: the latest state as it arrived (steady clock), and commands without waiting.
  bool latestState(torch::Tensor* state, double* stamp) override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (received_ <= 0 || latest_.fingertips.size() * 3 != static_cast<size_t>(info_.state_dim)) return false;
    const Eigen::VectorXd v = ros_bridge::fingertipVector(latest_);
    std::vector<float> f(v.data(), v.data() + v.size());
    *state = torch::tensor(f);
    *stamp = received_;
    return true;
  }
  void send(const torch::Tensor& action) override {
    const torch::Tensor a = action.to(torch::kFloat64).contiguous();
    modex::HandCommand cmd;
    cmd.header.stamp = ros::Time::now();
    cmd.action.assign(a.data_ptr<double>(), a.data_ptr<double>() + a.numel());
    for (double& x : cmd.action) {
      if (!std::isfinite(x)) return;  // never sent: the hand holds its last command
      x = std::clamp(x, -1.0, 1.0);
    }
    command_pub_.publish(cmd);
  }
  double controlPeriod() const {
    return (setting_ == Setting::kQuasiStatic ? info_.skip_frames_quasi_static : info_.skip_frames_sequential) *
           info_.timestep;
  }

  torch::Tensor observe() override {
    const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(std::max(1.0, 5 * controlPeriod()));
    while (ros::WallTime::now() < give_up) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (fresh_ && latest_.fingertips.size() * 3 == static_cast<size_t>(info_.state_dim)) {
          const Eigen::VectorXd v = ros_bridge::fingertipVector(latest_);
          std::vector<float> f(v.data(), v.data() + v.size());
          return torch::tensor(f);
        }
      }
      ros::WallDuration(0.002).sleep();
    }
    throw Error("the hand published no fresh state on " + state_sub_.getTopic() + " (stopped, or never started)");
  }

  void apply(const torch::Tensor& action) override {
    const torch::Tensor a = action.to(torch::kFloat64).contiguous();
    std::vector<double> v(a.data_ptr<double>(), a.data_ptr<double>() + a.numel());
    for (double& x : v) {
      if (!std::isfinite(x)) throw Error("refusing to send a non-finite action");
      x = std::clamp(x, -1.0, 1.0);
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      fresh_ = false;
    }
    modex::StepHand s;
    s.request.action = v;
    s.request.steps = 1;
    s.request.setting = settingName(setting_);
    if (step_client_.exists() && step_client_.call(s) && s.response.success) {
      std::lock_guard<std::mutex> lock(mutex_);
      latest_ = s.response.state;
      fresh_ = true;
      return;
    }
    modex::HandCommand cmd;  // a realtime or real hand: command, then wait a control period
    cmd.header.stamp = ros::Time::now();
    cmd.action = v;
    command_pub_.publish(cmd);
    ros::WallDuration(controlPeriod()).sleep();
  }

 private:
  void onState(const modex::HandState::ConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    latest_ = *msg;
    fresh_ = true;
    received_ = plan::steadySeconds();
  }

  modex::GetHandInfo::Response info_;
  Setting setting_;
  std::mutex mutex_;
  modex::HandState latest_;
  bool fresh_ = false;
  double received_ = 0;  // steady clock, when latest_ arrived
  ros::Subscriber state_sub_;
  ros::Publisher command_pub_;
  ros::ServiceClient step_client_;
};

class PlannerNode {
 public:
  PlannerNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : pnh_(pnh) {
    threads_ = threadsParam(pnh, "threads");  // bad input: refused before waiting for a hand
    plan::pinMathThreads(1);                  // the planner's threads each run one GEMM stream
    const std::string hand_ns = pnh.param<std::string>("hand_namespace", "hand");
    hand_nh_ = ros::NodeHandle(hand_ns);
    setting_ = parseSetting(pnh.param<std::string>("setting", "quasi_static"));
    mode_ = pnh.param<std::string>("mode", "sync");
    if (mode_ != "sync" && mode_ != "realtime") {
      throw Error("parameter ~mode is " + quotedValue(mode_) + " (expected sync or realtime)");
    }
    ros::ServiceClient info = hand_nh_.serviceClient<modex::GetHandInfo>("get_info");
    modex::GetHandInfo srv;
    if (!info.waitForExistence(ros::Duration(pnh.param("wait_for_hand", 30.0))) || !info.call(srv)) {
      throw Error("no hand answered " + info.getService());
    }
    info_ = srv.response;
    hand_.name = info_.name;
    hand_.state_dim = info_.state_dim;
    hand_.action_dim = info_.action_dim;
    hand_.hand_frame = info_.hand_frame;
    hand_.success_threshold_m = info_.success_threshold_m;
    hand_.yaml_text = info_.yaml;  // the gesture conventions live in the hand's YAML
    hand_.yaml_path = "hand '" + info_.name + "' (get_info)";
    hand_.fingertips = info_.fingertip_names;
    hand_.actuators = info_.actuator_names;
    hand_.finger_labels = info_.finger_labels;
    target_bound_m_ = pnh.param("target_bound_m", 1.0);
    if (!(target_bound_m_ > 0) || !std::isfinite(target_bound_m_)) throw Error("parameter ~target_bound_m must be > 0");
    const double model_gib = pnh.param("max_model_gib", 1.0);
    if (!(model_gib > 0) || !std::isfinite(model_gib)) throw Error("parameter ~max_model_gib must be > 0");
    max_model_bytes_ = static_cast<std::uintmax_t>(model_gib * (1ull << 30));
    env_ = std::make_unique<RosHand>(hand_nh_, info_, setting_);
    markers_ = pnh.advertise<visualization_msgs::MarkerArray>("markers", 1, true);
    realtime_pub_ = pnh.advertise<modex::RealtimeStatus>("realtime", 10);
    diagnostics_pub_ = pnh.advertise<diagnostic_msgs::DiagnosticArray>("/diagnostics", 10);
    startSandbox();
    services_.push_back(pnh.advertiseService("plan", &PlannerNode::onPlan, this));
    services_.push_back(pnh.advertiseService("reach", &PlannerNode::onReach, this));
    services_.push_back(pnh.advertiseService("stop", &PlannerNode::onStop, this));
    services_.push_back(pnh.advertiseService("gesture", &PlannerNode::onGesture, this));
    reorient_ = std::make_unique<ReorientService>(pnh, hand_nh_, &stop_, &busy_);
    rotate_ = std::make_unique<RotateService>(pnh, hand_nh_, &stop_, &busy_);
    ROS_INFO("planner_node: hand '%s' (%d fingertips, %d actions), %s setting, %s MPC, %d planner threads (%s)",
             hand_.name.c_str(), hand_.state_dim / 3, hand_.action_dim, settingName(setting_).c_str(), mode_.c_str(),
             threads_, plan::mathThreadsDescription().c_str());
    if (const std::string w = plan::blasKernelWarning(); !w.empty()) ROS_WARN("planner_node: %s", w.c_str());
  }

 private:
  // An integer in [1, 4 x cores], all cores when unset; anything else refused at start, naming it.
  static int threadsParam(ros::NodeHandle& pnh, const std::string& name) {
    if (!pnh.hasParam(name)) return plan::hardwareThreads();
    XmlRpc::XmlRpcValue x;
    if (!pnh.getParam(name, x) || x.getType() != XmlRpc::XmlRpcValue::TypeInt) {
      throw Error("parameter ~" + name + " must be an integer (planner threads; unset: all " +
                  std::to_string(plan::hardwareThreads()) + " cores)");
    }
    return plan::checkedThreads(static_cast<int>(x), "parameter ~" + name);
  }

  // (Re)loads models and the planner for a method when parameters changed.
  // (Re)loads the model files named by ~forward_model and ~inverse_model when they changed:
  // another path, or the same file written again (trainer_node retraining to one output).
  void loadModels() {
    const std::string fwd = pnh_.param<std::string>("forward_model", ""), inv = pnh_.param<std::string>("inverse_model", "");
    const FileVersion fv = FileVersion::of(fwd), iv = FileVersion::of(inv);
    if (fv != forward_version_ || iv != inverse_version_) {
      planners_.clear();
      models_ = plan::ModelSet();
      adaptation_.reset();  // adapted to the old models
      forward_version_ = fv;
      inverse_version_ = iv;
    }
    // kept only once every check passed: a refused file is checked again on the next request
    if (!models_.forward && !fwd.empty()) {
      checkInputFile(fwd, "~forward_model", max_model_bytes_);  // a FIFO or /dev/zero would block or never end
      auto model = std::make_shared<learn::InternalModel>(learn::loadModel(fwd));
      model->checkFor(hand_, learn::ModelKind::kForward, fwd);
      checkPredictsSanely(*model, "~forward_model " + quotedValue(fwd));
      models_.forward = model;
    }
    if (!models_.inverse && !inv.empty()) {
      checkInputFile(inv, "~inverse_model", max_model_bytes_);
      auto model = std::make_shared<learn::InternalModel>(learn::loadModel(inv));
      model->checkFor(hand_, learn::ModelKind::kInverse, inv);
      checkPredictsSanely(*model, "~inverse_model " + quotedValue(inv));
      models_.inverse = model;
    }
  }

  // A diverged model (non-finite weights, or outputs that overflow) is refused when it is
  // loaded: its plans would be NaN, or fail inside the optimiser with no useful reason.
  // Forward predictions at its own data's mean state must lie within 100 x ~target_bound_m.
  void checkPredictsSanely(learn::InternalModel& model, const std::string& what) const {
    torch::NoGradGuard no_grad;
    for (const auto& p : model.net()->parameters()) {
      if (!torch::isfinite(p).all().item<bool>()) throw Error(what + " has weights that are not finite (a diverged training)");
    }
    const learn::ModelInfo& info = model.info();
    const torch::Tensor mean = torch::tensor(info.state_mean).unsqueeze(0).expand({33, info.state_dim});
    const bool forward = info.kind == learn::ModelKind::kForward;
    const torch::Tensor out =
        forward ? model.predictNext(mean, torch::linspace(-1, 1, 33).unsqueeze(1).expand({33, info.action_dim}))
                : model.predictAction(mean, mean + torch::linspace(-0.02, 0.02, 33).unsqueeze(1));
    const double largest = out.abs().max().item<double>();
    const double limit = forward ? 100 * target_bound_m_ : 1.0;
    if (!std::isfinite(largest) || largest > limit) {
      throw Error(what + " predicts values that are not finite or absurd (|value| up to " + number(largest) +
                  ", limit " + number(limit) + ") at its own data's mean state (a diverged model)");
    }
  }

  plan::ReachPlanner& plannerFor(const std::string& method_name) {
    const plan::Method method = plan::parseMethod(method_name.empty() ? pnh_.param<std::string>("method", "modex")
                                                                      : method_name);
    loadModels();
    if (method != plan::Method::kSimCem && !models_.forward) {
      throw Error("no forward model: set ~forward_model to a model file (see modex train / trainer_node)");
    }
    if (method == plan::Method::kModex && !models_.inverse) {
      throw Error("modex needs an inverse model: set ~inverse_model");
    }
    if (method == plan::Method::kSimCem) {
      throw Error("sim_cem plans with the simulator itself; use it in-process (modex eval reach), not through ROS");
    }
    auto it = planners_.find(method);
    if (it == planners_.end()) {
      plan::PlannerConfig cfg = plan::PlannerConfig::defaults(setting_, hand_.name);
      cfg.horizon = pnh_.param("horizon", cfg.horizon);
      cfg.iterations = pnh_.param("iterations", cfg.iterations);
      cfg.samples = pnh_.param("samples", cfg.samples);
      cfg.elites = pnh_.param("elites", cfg.elites);
      cfg.beta = pnh_.param("beta", cfg.beta);
      cfg.epsilon = pnh_.param("epsilon", cfg.epsilon);
      cfg.rs_samples = pnh_.param("rs_samples", cfg.rs_samples);
      cfg.threads = threads_;
      // sample counts that would exhaust memory or never finish a step
      if (cfg.samples > 1000000 || cfg.rs_samples > 10000000 || cfg.iterations > 10000) {
        throw Error("planner parameters out of range: ~samples " + std::to_string(cfg.samples) + " (at most 1000000), " +
                    "~rs_samples " + std::to_string(cfg.rs_samples) + " (at most 10000000), ~iterations " +
                    std::to_string(cfg.iterations) + " (at most 10000)");
      }
      it = planners_.emplace(method, std::make_unique<plan::ReachPlanner>(hand_, setting_, method, cfg, models_)).first;
    }
    return *it->second;
  }

  // A sphere at fingertip k of `tips` ([S], float64, contiguous), in the hand frame.
  visualization_msgs::Marker fingertipSphere(const std::string& ns, int k, const torch::Tensor& tips,
                                             double diameter) const {
    visualization_msgs::Marker m;
    m.header.frame_id = hand_.hand_frame;
    m.header.stamp = ros::Time::now();
    m.ns = ns;
    m.id = k;
    m.type = visualization_msgs::Marker::SPHERE;
    m.pose.position.x = tips[3 * k].item<double>();
    m.pose.position.y = tips[3 * k + 1].item<double>();
    m.pose.position.z = tips[3 * k + 2].item<double>();
    m.pose.orientation.w = 1;
    m.scale.x = m.scale.y = m.scale.z = diameter;
    return m;
  }

  void publishMarkers(const torch::Tensor& target, const torch::Tensor& predicted) {
    visualization_msgs::MarkerArray array;
    const int fingers = hand_.state_dim / 3;
    const torch::Tensor t = target.to(torch::kFloat64).contiguous();
    for (int k = 0; k < fingers; ++k) {
      visualization_msgs::Marker m = fingertipSphere("target", k, t, 2 * hand_.success_threshold_m);
      m.color.g = 0.9f;
      m.color.a = 0.5f;
      array.markers.push_back(m);
      if (predicted.defined()) {
        visualization_msgs::Marker line = m;
        line.ns = "imagined";
        line.type = visualization_msgs::Marker::LINE_STRIP;
        line.pose = geometry_msgs::Pose();
        line.pose.orientation.w = 1;
        line.scale.x = 0.003;
        line.color.g = 0.4f;
        line.color.b = 1.0f;
        line.color.a = 1.0f;
        const torch::Tensor p = predicted.to(torch::kFloat64).contiguous();
        for (int64_t h = 0; h < p.size(0); ++h) {
          geometry_msgs::Point q;
          q.x = p[h][3 * k].item<double>();
          q.y = p[h][3 * k + 1].item<double>();
          q.z = p[h][3 * k + 2].item<double>();
          line.points.push_back(q);
        }
        array.markers.push_back(line);
      }
    }
    markers_.publish(array);
  }

  // --- request checks: each throws naming the field, before anything is planned or moved ---

  // The hand's state dim of finite values, each within ~target_bound_m of the hand frame's origin.
  torch::Tensor checkedTarget(const std::vector<double>& target) const {
    const torch::Tensor t = plan::checkedTarget(target, hand_);  // length and finiteness
    for (size_t i = 0; i < target.size(); ++i) {
      if (std::abs(target[i]) > target_bound_m_) {
        throw Error("target[" + std::to_string(i) + "] is " + number(target[i]) +
                    " m, outside the plausible workspace (|value| <= " + number(target_bound_m_) +
                    " m in the hand frame, ~target_bound_m)");
      }
    }
    return t;
  }

  // A method this node plans with (empty: ~method).
  void checkMethod(const std::string& name) const {
    const std::string m = name.empty() ? pnh_.param<std::string>("method", "modex") : name;
    plan::Method method;
    try {
      method = plan::parseMethod(m);
    } catch (const Error&) {
      throw Error("method: unknown method " + quotedValue(m, 40) + (name.empty() ? " (from ~method)" : "") +
                  " (expected modex, fm_cem, fm_rs or fm_bgd)");
    }
    if (method == plan::Method::kSimCem) {
      throw Error("method: sim_cem plans with the simulator itself; use it in-process (modex eval reach), not through ROS");
    }
  }

  // An MPC step count: 0 takes the node's parameter (`param`), else 1..max.
  static void checkSteps(const std::string& field, int steps, int max, const std::string& param) {
    if (steps < 0 || steps > max) {
      throw Error(field + " is " + std::to_string(steps) + " (expected 1.." + std::to_string(max) + ", or 0 for " + param +
                  ")");
    }
  }

  // The results a success reports: every value finite.
  static void checkFinite(const std::string& what, const std::vector<double>& values) {
    for (size_t i = 0; i < values.size(); ++i) {
      if (!std::isfinite(values[i])) {
        throw Error("the plan's " + what + "[" + std::to_string(i) + "] is " + number(values[i]) +
                    " (the model diverged on this request)");
      }
    }
  }

  void checkGestureRequest(const modex::Gesture::Request& req) const {
    const int given = !req.name.empty() + !req.text.empty() + !req.source.empty();
    if (given != 1) throw Error("give exactly one of name, text or source (got " + std::to_string(given) + ")");
    auto text_field = [](const std::string& field, const std::string& v, size_t max) {
      if (v.size() > max) {
        throw Error(field + " has " + std::to_string(v.size()) + " characters (at most " + std::to_string(max) + ")");
      }
      if (std::strlen(v.c_str()) != v.size()) throw Error(field + " " + quotedValue(v, 40) + " contains a NUL byte");
    };
    text_field("name", req.name, 64);
    text_field("text", req.text, 2000);
    text_field("source", req.source, 20000);
    checkSteps("max_steps", req.max_steps, 100, "~gesture_steps");
    if (req.name.empty() && req.save_as.empty()) return;
    const std::string library_path =
        pnh_.param<std::string>("gesture_library", gesture::GestureLibrary::defaultPath(hand_.name));
    const gesture::GestureLibrary library = gesture::GestureLibrary::load(library_path, hand_.name);
    if (!req.name.empty() && !library.find(req.name)) {
      throw Error("name: the gesture library " + library_path + " has no gesture " + quotedValue(req.name));
    }
    if (!req.save_as.empty()) {
      try {
        gesture::checkedGestureName(req.save_as);
      } catch (const Error&) {
        throw Error("save_as " + quotedValue(req.save_as, 48) +
                    " is not an allowed gesture name (lowercase letters, digits and '_', 1-40 characters)");
      }
      if (library.find(req.save_as)) {
        throw Error("save_as: the gesture library " + library_path + " already has a gesture '" + req.save_as + "'");
      }
    }
  }

  // The online adaptation of the models in use, while ~adapt is true (created on first use).
  AdaptationMonitor* adaptation() {
    if (!pnh_.param("adapt", false)) {
      adaptation_.reset();
      return nullptr;
    }
    if (!adaptation_) adaptation_ = std::make_unique<AdaptationMonitor>(pnh_, hand_, setting_, models_);
    return adaptation_.get();
  }

  // Adapted models, from the next planning step on, for every planner of this node.
  void swapModels(const plan::ModelSet& adapted) {
    models_.forward = adapted.forward;
    models_.inverse = adapted.inverse;
    for (auto it = planners_.begin(); it != planners_.end();) {
      try {
        it->second->replaceModels(models_);
        ++it;
      } catch (const std::exception& e) {
        ROS_WARN("planner_node: the %s planner cannot take the adapted models (%s); it is rebuilt on its next use",
                 plan::methodName(it->first).c_str(), e.what());
        it = planners_.erase(it);
      }
    }
  }

  // ~reach with ~mode realtime: plan::reachRealtime against the hand's own clock.
  void reachRealtime(plan::ReachPlanner& planner, const torch::Tensor& target, int max_steps, double timeout,
                     modex::Reach::Response& res) {
    if (pnh_.param("adapt", false)) {
      ROS_WARN_ONCE("planner_node: ~adapt works with ~mode sync only; real-time reaches are not adapted to");
    }
    plan::RealtimeConfig rc;
    rc.control_period_s = env_->controlPeriod();
    rc.max_steps = max_steps;
    rc.timeout_s = timeout;
    rc.max_state_age_s = pnh_.param("realtime_max_state_age", rc.max_state_age_s);
    bool warned = false;
    auto report = [&](const plan::RealtimeStats& s) {
      if (!warned && s.replans > 0 && s.median_plan_ms > 1000 * rc.control_period_s) {
        // accepted, never silently: the commands come from older plans than the hand's rate asks for
        warned = true;
        ROS_WARN("planner_node: real-time plans take %.1f ms (median), longer than the %.1f ms control period: "
                 "each command comes from a plan about %.1f periods old (%.0f ms); plan with fewer ~samples or "
                 "~iterations, or more ~threads, to keep up",
                 s.median_plan_ms, 1000 * rc.control_period_s, s.median_plan_age_ms / (1000 * rc.control_period_s),
                 s.median_plan_age_ms);
      }
      modex::RealtimeStatus m;
      m.header.stamp = ros::Time::now();
      m.commands = s.commands;
      m.deadline_misses = s.deadline_misses;
      m.replans = s.replans;
      m.replans_per_s = s.replans_per_s;
      m.median_plan_ms = s.median_plan_ms;
      m.median_plan_age_ms = s.median_plan_age_ms;
      m.max_plan_age_ms = s.max_plan_age_ms;
      m.max_lateness_ms = s.max_lateness_ms;
      m.control_period_ms = 1000 * rc.control_period_s;
      realtime_pub_.publish(m);
      diagnostic_msgs::DiagnosticStatus d;
      d.name = "planner: realtime MPC";
      d.hardware_id = hand_.name;
      const bool late = s.commands > 0 && s.deadline_misses * 20 > s.commands;  // over 5 % of commands late
      d.level = late ? diagnostic_msgs::DiagnosticStatus::WARN : diagnostic_msgs::DiagnosticStatus::OK;
      d.message = late ? "commands miss their deadlines" : "on time";
      for (const auto& [k, v] : std::vector<std::pair<std::string, double>>{
               {"commands", s.commands}, {"deadline_misses", s.deadline_misses}, {"replans_per_s", s.replans_per_s},
               {"median_plan_ms", s.median_plan_ms}, {"median_plan_age_ms", s.median_plan_age_ms},
               {"max_lateness_ms", s.max_lateness_ms}}) {
        diagnostic_msgs::KeyValue kv;
        kv.key = k;
        kv.value = std::to_string(v);
        d.values.push_back(kv);
      }
      diagnostic_msgs::DiagnosticArray a;
      a.header.stamp = m.header.stamp;
      a.status.push_back(d);
      diagnostics_pub_.publish(a);
      if (!ros::ok()) stop_ = true;
    };
    const plan::RealtimeResult r =
        plan::reachRealtime(planner, *env_, target, hand_.success_threshold_m, rc, &stop_, report);
    if (!std::isfinite(r.final_error_m)) throw Error("the final error is not finite");
    res.success = true;
    res.reached = r.success;
    res.final_error_m = r.final_error_m;
    res.steps = static_cast<int>(r.stats.commands);
    res.step_ms = {r.stats.median_plan_ms};
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "%s (realtime) after %ld commands, error %.2f cm; %ld replans (%.1f/s, median %.1f ms), plan age "
                  "median %.0f ms, %ld deadline misses",
                  r.ended.c_str(), r.stats.commands, 100 * r.final_error_m, r.stats.replans, r.stats.replans_per_s,
                  r.stats.median_plan_ms, r.stats.median_plan_age_ms, r.stats.deadline_misses);
    res.message = buf;
    ROS_INFO("planner_node: reach %s", res.message.c_str());
  }

  bool onPlan(modex::PlanReach::Request& req, modex::PlanReach::Response& res) {
    res.success = false;
    try {
      checkedTarget(req.target);
      checkMethod(req.method);
    } catch (const std::exception& e) {
      res.message = e.what();
      return true;
    }
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy.owns_lock()) {
      res.message = "busy: a reach is running (call ~stop first)";
      return true;
    }
    try {
      const torch::Tensor target = checkedTarget(req.target);
      plan::ReachPlanner& planner = plannerFor(req.method);
      const plan::PlanResult p = planner.plan(env_->observe(), target);
      const torch::Tensor a = p.actions.to(torch::kFloat64).contiguous(), s = p.predicted.to(torch::kFloat64).contiguous();
      res.horizon = static_cast<int>(p.actions.size(0));
      res.actions.assign(a.data_ptr<double>(), a.data_ptr<double>() + a.numel());
      res.predicted.assign(s.data_ptr<double>(), s.data_ptr<double>() + s.numel());
      res.cost = p.cost;
      res.compute_ms = p.compute_ms;
      res.samples = p.samples_used;
      checkFinite("actions", res.actions);
      checkFinite("predicted", res.predicted);
      checkFinite("cost", {res.cost});
      res.success = true;
      res.message = "planned with " + plan::methodName(planner.method());
      publishMarkers(target, p.predicted);
    } catch (const std::exception& e) {
      res.message = e.what();
      ROS_WARN("planner_node: plan failed: %s", e.what());
    }
    return true;
  }

  bool onReach(modex::Reach::Request& req, modex::Reach::Response& res) {
    res.success = false;
    try {
      checkedTarget(req.target);
      checkMethod(req.method);
      checkSteps("max_steps", req.max_steps, 100000, "~max_steps");
      if (!std::isfinite(req.timeout) || req.timeout < 0 || req.timeout > 1e6) {
        throw Error("timeout is " + number(req.timeout) + " s (expected 0 for none, or up to 1e6 s)");
      }
    } catch (const std::exception& e) {
      res.message = e.what();
      return true;
    }
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy.owns_lock()) {
      res.message = "busy: a reach is running (call ~stop first)";
      return true;
    }
    stop_ = false;
    try {
      const torch::Tensor target = checkedTarget(req.target);
      plan::ReachPlanner& planner = plannerFor(req.method);
      plan::MpcConfig mpc;
      mpc.max_steps = req.max_steps > 0 ? req.max_steps
                                        : pnh_.param("max_steps", setting_ == Setting::kQuasiStatic ? 1 : 50);
      mpc.success_threshold_m = hand_.success_threshold_m;
      const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(req.timeout > 0 ? req.timeout : 1e9);
      if (mode_ == "realtime") {
        reachRealtime(planner, target, mpc.max_steps, req.timeout, res);
        return true;
      }
      std::atomic<bool> stop_or_timeout{false};
      AdaptationMonitor* monitor = adaptation();
      const int episode = reach_episode_++;
      auto on_step = [&](const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& n) {
        try {
          if (std::optional<plan::ModelSet> adapted = monitor->onStep(s, a, n, episode)) swapModels(*adapted);
        } catch (const std::exception& e) {  // adaptation never stops a reach
          ROS_WARN_THROTTLE(5, "planner_node: online adaptation skipped a step: %s", e.what());
        }
      };
      const plan::MpcResult r = planner.reach(
          *env_, target, mpc, &stop_or_timeout,
          [&](const plan::PlanResult& p) {
            publishMarkers(target, p.predicted);
            if (stop_ || ros::WallTime::now() > deadline || !ros::ok()) stop_or_timeout = true;
          },
          monitor ? plan::ReachPlanner::StepCallback(on_step) : nullptr);
      res.success = true;
      res.reached = r.success;
      res.final_error_m = r.final_error_m;
      res.steps = r.steps;
      res.step_ms = r.step_ms;
      if (!std::isfinite(r.final_error_m)) throw Error("the final error is not finite after " + std::to_string(r.steps) + " steps");
      res.message = std::string(r.success ? "reached" : (r.stopped ? "stopped" : "not reached")) + " after " +
                    std::to_string(r.steps) + " steps, error " + std::to_string(100 * r.final_error_m) + " cm";
      ROS_INFO("planner_node: reach %s", res.message.c_str());
    } catch (const std::exception& e) {
      res.message = e.what();
      ROS_WARN("planner_node: reach failed: %s", e.what());
    }
    return true;
  }

  void publishGestureMarkers(const std::string& name, const torch::Tensor& predicted) {
    visualization_msgs::MarkerArray array;
    visualization_msgs::Marker clear;
    clear.action = visualization_msgs::Marker::DELETEALL;
    array.markers.push_back(clear);
    const torch::Tensor p = predicted.to(torch::kFloat64).contiguous();
    for (int k = 0; k < hand_.state_dim / 3; ++k) {
      visualization_msgs::Marker m = fingertipSphere("gesture", k, p, 0.015);
      m.color.r = 0.9f;
      m.color.b = 0.9f;
      m.color.a = 0.7f;
      array.markers.push_back(m);
    }
    visualization_msgs::Marker text;
    text.header.frame_id = hand_.hand_frame;
    text.header.stamp = ros::Time::now();
    text.ns = "gesture_name";
    text.type = visualization_msgs::Marker::TEXT_VIEW_FACING;
    text.pose.position.z = 0.25;
    text.pose.orientation.w = 1;
    text.scale.z = 0.03;
    text.color.r = text.color.g = text.color.b = text.color.a = 1.0f;
    text.text = name;
    array.markers.push_back(text);
    markers_.publish(array);
  }

  // The helper for untrusted cost functions. Without it (no executable, no
  // seccomp) the node still serves library gestures and says why at startup.
  void startSandbox() {
    try {
      gesture::SandboxLimits lim;
      lim.memory_mb = static_cast<std::size_t>(pnh_.param("sandbox_memory_mb", static_cast<int>(lim.memory_mb)));
      lim.call_cap_ms = pnh_.param("sandbox_call_cap_ms", lim.call_cap_ms);
      lim.compile_deadline_ms = pnh_.param("sandbox_compile_ms", lim.compile_deadline_ms);
      sandbox_ = std::make_unique<gesture::CostSandbox>(pnh_.param<std::string>("cost_sandbox", ""), lim);
      sandbox_->ensureReady();
      ROS_INFO("planner_node: cost sandbox %s ready (%zu MB, compile %.0f ms, calls at most %.0f ms)",
               sandbox_->executable().c_str(), lim.memory_mb, lim.compile_deadline_ms, lim.call_cap_ms);
    } catch (const std::exception& e) {
      sandbox_.reset();
      sandbox_problem_ = e.what();
      ROS_ERROR("planner_node: %s. Gestures from an LLM or a request's source are refused; library gestures work.",
                e.what());
    }
  }

  gesture::CostSandbox& untrustedSandbox() const {
    if (!sandbox_) {
      throw Error("refused: cost functions from an LLM or a request run only in the cost sandbox, which is not "
                  "available: " + sandbox_problem_);
    }
    return *sandbox_;
  }

  gesture::LlmConfig llmConfig() const {
    gesture::LlmConfig c;
    c.url = pnh_.param<std::string>("llm_url", "");
    if (c.url.empty()) throw Error("no LLM server: set ~llm_url (e.g. http://127.0.0.1:8080/v1 for llama.cpp)");
    c.model = pnh_.param<std::string>("llm_model", c.model);
    c.api_key_env = pnh_.param<std::string>("llm_api_key_env", c.api_key_env);
    c.timeout_s = pnh_.param("llm_timeout", c.timeout_s);
    c.retries = pnh_.param("llm_retries", c.retries);
    return c;
  }

  bool onGesture(modex::Gesture::Request& req, modex::Gesture::Response& res) {
    res.success = false;
    try {
      checkGestureRequest(req);  // save_as too: a name refused after the hand moved is too late
    } catch (const std::exception& e) {
      res.message = e.what();
      return true;
    }
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy.owns_lock()) {
      res.message = "busy: a reach or gesture is running (call ~stop first)";
      return true;
    }
    stop_ = false;
    try {
      const int given = !req.name.empty() + !req.text.empty() + !req.source.empty();
      if (given != 1) throw Error("give exactly one of name, text or source (got " + std::to_string(given) + ")");
      if (setting_ != Setting::kQuasiStatic) {
        throw Error("gestures use the quasi-static internal model: run this planner with ~setting quasi_static");
      }
      const gesture::GestureConventions conventions = gesture::loadConventions(hand_);
      const std::string library_path =
          pnh_.param<std::string>("gesture_library", gesture::GestureLibrary::defaultPath(hand_.name));
      gesture::GestureLibrary library = gesture::GestureLibrary::load(library_path, hand_.name);
      std::string source, label;
      gesture::CostSandbox* sandbox = nullptr;  // none: in-process (trusted)
      if (!req.name.empty()) {
        const gesture::LibraryGesture* g = library.find(req.name);
        if (!g) throw Error("the gesture library " + library_path + " has no gesture '" + req.name + "'");
        source = g->source;
        label = g->name;
        if (!g->trusted()) sandbox = &untrustedSandbox();
      } else if (!req.text.empty()) {
        sandbox = &untrustedSandbox();
        const gesture::LlmClient client(llmConfig());
        source = gesture::generateCostFunction(client, conventions, library, req.text).source;
        label = req.text;
      } else {
        sandbox = &untrustedSandbox();
        source = req.source;
        label = "cost function";
      }
      res.cost_source = source;
      res.evaluated_in = sandbox ? "sandbox" : "in-process";
      gesture::ScriptCost cost(source, conventions, env_->observe(), {}, sandbox);  // refused here: nothing has moved
      res.function_name = cost.source().function_name;
      loadModels();
      if (!models_.forward) throw Error("no forward model: set ~forward_model to a quasi-static model file");
      gesture::GestureConfig cfg = gesture::GestureConfig::defaults(hand_.name);
      cfg.mpc_steps = req.max_steps > 0 ? req.max_steps : pnh_.param("gesture_steps", cfg.mpc_steps);
      cfg.planner.threads = threads_;
      gesture::GesturePlanner planner(hand_, models_, cfg);
      // stop_ itself reaches into every cost call: ~stop interrupts a running evaluation
      const gesture::GestureResult r = planner.realise(*env_, cost, &stop_, [&](const plan::PlanResult& p) {
        publishGestureMarkers(label, p.predicted[p.predicted.size(0) - 1]);
        if (!ros::ok()) stop_ = true;
      });
      const torch::Tensor f = r.final_state.to(torch::kFloat64).contiguous();
      res.final_fingertips.assign(f.data_ptr<double>(), f.data_ptr<double>() + f.numel());
      res.predicted_cost = r.predicted_cost;
      res.final_cost = r.final_cost;
      res.steps = r.steps;
      res.step_ms = r.step_ms;
      checkFinite("final_fingertips", res.final_fingertips);
      if (r.stopped && !std::isfinite(r.final_cost)) {
        // the stop killed the sandboxed cost function: there is no cost to report, and a
        // reply that says success carries no non-finite value
        res.message = "stopped by ~stop after " + std::to_string(r.steps) +
                      " steps; the hand holds its last pose; the final cost was not evaluated";
        ROS_INFO("planner_node: gesture %s", res.message.c_str());
        return true;
      }
      checkFinite("cost", {res.predicted_cost, res.final_cost});
      if (!req.save_as.empty()) {
        gesture::LibraryGesture g;
        g.name = gesture::checkedGestureName(req.save_as);
        g.description = req.text.empty() ? label : req.text;
        g.origin = req.text.empty() ? "user" : "llm " + pnh_.param<std::string>("llm_model", "");
        g.source = source;
        library.add(g, false);
        library.save(library_path);
      }
      res.success = true;
      res.message = std::string(r.stopped ? "stopped" : "done") + ": " + res.function_name + ", " +
                    std::to_string(r.steps) + " steps, final cost " + std::to_string(r.final_cost) +
                    (req.save_as.empty() ? "" : ", saved as '" + req.save_as + "' in " + library_path);
      ROS_INFO("planner_node: gesture %s", res.message.c_str());
    } catch (const std::exception& e) {
      res.message = e.what();
      ROS_WARN("planner_node: gesture failed: %s", e.what());
    }
    return true;
  }

  bool onStop(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    stop_ = true;
    res.success = true;
    res.message = "a running reach stops after its current step, a running gesture at once; the hand holds";
    return true;
  }

  ros::NodeHandle pnh_, hand_nh_;
  double target_bound_m_ = 1.0;
  std::uintmax_t max_model_bytes_ = 0;
  int threads_ = 1;
  modex::GetHandInfo::Response info_;
  HandDescription hand_;
  Setting setting_;
  std::unique_ptr<RosHand> env_;
  FileVersion forward_version_, inverse_version_;  // of the files models_ were loaded from
  plan::ModelSet models_;
  std::map<plan::Method, std::unique_ptr<plan::ReachPlanner>> planners_;
  std::mutex busy_;
  std::atomic<bool> stop_{false};
  std::unique_ptr<gesture::CostSandbox> sandbox_;  // null: it could not start (sandbox_problem_ says why)
  std::string sandbox_problem_;
  std::unique_ptr<ReorientService> reorient_;
  std::unique_ptr<RotateService> rotate_;
  std::unique_ptr<AdaptationMonitor> adaptation_;  // while ~adapt is true
  std::string mode_ = "sync";                      // ~mode: sync | realtime
  ros::Publisher realtime_pub_, diagnostics_pub_;
  int reach_episode_ = 0;                          // each reach is an episode of the adaptation's data
  ros::Publisher markers_;
  std::vector<ros::ServiceServer> services_;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "planner");
  ros::NodeHandle nh, pnh("~");
  ros::AsyncSpinner spinner(3);  // state, a long reach or gesture, and stop at once
  spinner.start();
  try {
    modex::PlannerNode node(nh, pnh);
    ros::waitForShutdown();
  } catch (const std::exception& e) {
    ROS_FATAL("planner_node: %s", e.what());
    return 1;
  }
  return 0;
}
