// trainer_node: trains internal models on request.
//   ~train      (modex/TrainModel)    forward or inverse model from bags or a topic
//   ~fine_tune  (modex/FineTuneModel) the adaptation study: a model refit after a fault
//   ~cancel     (std_srvs/Trigger)    stop the running training (after its epoch) or topic collection (now)
//   ~progress   (modex/TrainProgress) one message per epoch
// A training blocks its caller and is checkpointed every epoch; called again
// with the same output after a kill, it resumes. It runs on one of the
// spinner's threads, so the others keep serving cancel, and a clear "busy" to
// a second training, meanwhile. Every request is checked whole (fields, paths,
// the data's dimensions against the hand it names) before training starts.
#include <ros/names.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <mutex>

#include "modex/core/threads.h"
#include "modex/FineTuneModel.h"
#include "modex/TrainModel.h"
#include "modex/TrainProgress.h"
#include "modex/core/error.h"
#include "modex/core/input_checks.h"
#include "modex/core/inhand.h"
#include "modex/learn/inhand_model.h"
#include "modex/learn/trainer.h"
#include "modex/ros/transition_bag.h"

namespace modex {

namespace {

// What one request may ask for. Beyond these a training would exhaust memory,
// or never end, long before it could be useful.
constexpr int kMaxEpochs = 100000;
constexpr int kMaxLayers = 16;
constexpr int kMaxWidth = 4096;
constexpr double kMaxHiddenWeights = 16e6;  // between hidden layers: 64 MB of weights, ~4x that with Adam's state
constexpr int kMaxBatch = 65536;
constexpr int kMaxHorizon = 1000;
constexpr int kMaxPatience = 100000;
constexpr double kMaxCollectTimeout = 600.0;
constexpr size_t kMaxBags = 1000;
constexpr int kMaxSamples = 10000000;

// An integer field: in [lo, hi], or 0 where 0 means something (`zero`, non-empty).
void requireInt(const std::string& field, long long v, long long lo, long long hi, const std::string& zero = "") {
  if (v == 0 && !zero.empty()) return;
  if (v < lo || v > hi) {
    throw Error(field + " is " + std::to_string(v) + " (expected " + std::to_string(lo) + ".." + std::to_string(hi) +
                (zero.empty() ? "" : ", or 0 for " + zero) + ")");
  }
}

// A real field: finite and in (0, hi], or 0 where 0 means something.
void requirePositive(const std::string& field, double v, double hi, const std::string& zero = "") {
  if (v == 0 && !zero.empty()) return;
  if (!std::isfinite(v) || !(v > 0) || v > hi) {
    throw Error(field + " is " + number(v) + " (expected a value in (0, " + number(hi) + "]" +
                (zero.empty() ? "" : ", or 0 for " + zero) + ")");
  }
}

void requireHidden(const std::string& field, const std::vector<int>& hidden) {
  if (hidden.size() > static_cast<size_t>(kMaxLayers)) {
    throw Error(field + " lists " + std::to_string(hidden.size()) + " layers (at most " + std::to_string(kMaxLayers) + ")");
  }
  double weights = 0;
  for (size_t i = 0; i < hidden.size(); ++i) {
    requireInt(field + "[" + std::to_string(i) + "]", hidden[i], 1, kMaxWidth);
    if (i > 0) weights += static_cast<double>(hidden[i - 1]) * hidden[i];
  }
  if (weights > kMaxHiddenWeights) {
    throw Error(field + " has " + number(weights) + " weights between its layers (at most " + number(kMaxHiddenWeights) +
                ")");
  }
}

std::string utcTime(std::time_t t) {
  char buf[32];
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::strftime(buf, sizeof buf, "%H:%M:%S UTC", &tm);
  return buf;
}

}  // namespace

class TrainerNode {
 public:
  TrainerNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : nh_(nh), pnh_(pnh) {
    threads_ = checkedThreadCount(pnh.param("threads", 1.0), "parameter ~threads");
    package_root_ = pnh.param<std::string>("package_root", defaultPackageRoot());
    const double bag_gib = pnh.param("max_bag_gib", 4.0), model_gib = pnh.param("max_model_gib", 1.0);
    if (!(bag_gib > 0) || !(model_gib > 0) || !std::isfinite(bag_gib) || !std::isfinite(model_gib)) {
      throw Error("parameters ~max_bag_gib and ~max_model_gib must be > 0");
    }
    max_bag_bytes_ = static_cast<std::uintmax_t>(bag_gib * (1ull << 30));
    max_model_bytes_ = static_cast<std::uintmax_t>(model_gib * (1ull << 30));
    progress_pub_ = pnh.advertise<modex::TrainProgress>("progress", 100);
    services_.push_back(pnh.advertiseService("train", &TrainerNode::onTrain, this));
    services_.push_back(pnh.advertiseService("fine_tune", &TrainerNode::onFineTune, this));
    services_.push_back(pnh.advertiseService("cancel", &TrainerNode::onCancel, this));
    ROS_INFO("trainer_node: ready (%s)", pnh.resolveName("train").c_str());
  }

 private:
  // One training at a time. Holding a Job marks the node busy; a cancel
  // reaches only the job that is running when it arrives.
  class Job {
   public:
    Job(TrainerNode& node, const std::string& what, const std::string& output) : node_(node) {
      std::lock_guard<std::mutex> lock(node_.job_mutex_);
      if (node_.running_) {
        busy_ = "busy: training " + quotedValue(node_.job_output_) + " (" + node_.job_what_ + ") since " +
                utcTime(node_.job_since_) + "; call ~cancel to stop it";
        return;
      }
      node_.running_ = true;
      node_.cancel_ = false;
      node_.job_what_ = what;
      node_.job_output_ = output;
      node_.job_since_ = std::time(nullptr);
      owns_ = true;
    }
    ~Job() {
      if (!owns_) return;
      std::lock_guard<std::mutex> lock(node_.job_mutex_);
      node_.running_ = false;
      node_.cancel_ = false;
    }
    const std::string& busy() const { return busy_; }

   private:
    TrainerNode& node_;
    bool owns_ = false;
    std::string busy_;
  };

  // Transitions from a topic until `quiet` seconds pass without one, or a cancel.
  TransitionSet collect(const std::string& topic, double quiet) {
    TransitionSet data;
    std::mutex m;
    std::string error;
    // wall time: under /use_sim_time with no clock, ROS time would stand still
    ros::WallTime last = ros::WallTime::now();
    ros::NodeHandle nh;
    ros::Subscriber sub = nh.subscribe<modex::Transition>(topic, 10000, [&](const modex::Transition::ConstPtr& t) {
      std::lock_guard<std::mutex> lock(m);
      last = ros::WallTime::now();
      if (!error.empty()) return;
      try {
        ros_bridge::appendMessage(*t, &data, "topic " + topic);
      } catch (const Error& e) {
        error = e.what();
      }
    });
    ROS_INFO("trainer_node: collecting transitions from %s", sub.getTopic().c_str());
    bool cancelled = false;
    while (!cancelled) {
      ros::WallDuration(0.02).sleep();
      std::lock_guard<std::mutex> lock(m);
      cancelled = cancel_ || !ros::ok();
      if ((ros::WallTime::now() - last).toSec() > quiet) break;
    }
    sub.shutdown();  // outside the lock: it waits for a callback that may be waiting for it
    if (cancelled) {
      throw Error("cancelled while collecting from " + topic + " (" + std::to_string(data.size()) +
                  " transitions so far); nothing was trained");
    }
    if (!error.empty()) throw Error(error);
    if (data.size() == 0) throw Error("no transitions arrived on " + topic + " within " + number(quiet) + " s");
    data.validate("topic " + topic);
    return data;
  }

  // The source of transitions: bags (checked files) or a topic (a valid name), not both.
  void checkSource(const std::vector<std::string>& bags, const std::string& topic, double collect_timeout) const {
    if (!bags.empty() && !topic.empty()) throw Error("bags and topic are both given (give one)");
    if (bags.size() > kMaxBags) {
      throw Error("bags lists " + std::to_string(bags.size()) + " files (at most " + std::to_string(kMaxBags) + ")");
    }
    for (size_t i = 0; i < bags.size(); ++i) checkInputFile(bags[i], "bags[" + std::to_string(i) + "]", max_bag_bytes_);
    if (bags.empty()) {
      if (topic.empty()) throw Error("bags and topic are both empty: give bags or a topic to collect transitions from");
      std::string why;
      if (std::strlen(topic.c_str()) != topic.size() || !ros::names::validate(topic, why)) {
        throw Error("topic " + quotedValue(topic) + " is not a valid ROS name" + (why.empty() ? "" : " (" + why + ")"));
      }
    }
    requirePositive("collect_timeout", collect_timeout, kMaxCollectTimeout, "5 s");
  }

  static bool isJointModelData(const TransitionSet& data, const HandDescription& hand) {
    return data.hand == "xhand" && data.state_dim == inhandLayout("xhand").hand_dim && data.action_dim == hand.action_dim;
  }

  TransitionSet loadData(const std::vector<std::string>& bags, const std::string& topic, double timeout, bool recover) {
    TransitionSet data =
        !bags.empty() ? ros_bridge::readTransitionBags(bags, recover) : collect(topic, timeout > 0 ? timeout : 5.0);
    // a model claims the hand its data name: the data must have that hand's dimensions
    const std::string where = bags.empty() ? "topic " + topic : bags.size() == 1 ? "bag " + bags[0] : "the bags";
    HandDescription hand;
    try {
      hand = loadHand(data.hand, package_root_);
    } catch (const Error& e) {
      throw Error(where + " holds transitions for hand " + quotedValue(data.hand) + ", which cannot be checked: " + e.what());
    }
    // the XHAND rotation's hand model (rotate_service.h) is over the 12 joint positions, not the fingertips
    if (isJointModelData(data, hand)) return data;
    if (data.state_dim != hand.state_dim || data.action_dim != hand.action_dim) {
      throw Error(where + " names hand '" + hand.name + "' but its transitions have state dim " +
                  std::to_string(data.state_dim) + " and action dim " + std::to_string(data.action_dim) + "; hand '" +
                  hand.name + "' has state dim " + std::to_string(hand.state_dim) + " and action dim " +
                  std::to_string(hand.action_dim));
    }
    return data;
  }

  learn::EpochCallback progressFor(const std::string& job) {
    return [this, job](const learn::EpochReport& r) {
      modex::TrainProgress p;
      p.job = job;
      p.epoch = r.epoch;
      p.epochs = r.epochs;
      p.train_loss = r.train_loss;
      p.validation_loss = r.validation_loss;
      p.validation_mse_m2 = r.validation_mse_m2;
      p.learning_rate = r.learning_rate;
      p.elapsed_s = r.elapsed_s;
      p.eta_s = r.eta_s;
      progress_pub_.publish(p);
      ROS_INFO("trainer_node: %s epoch %d/%d train %.5f val %.5f lr %.1e eta %.0f s", job.c_str(), r.epoch, r.epochs,
               r.train_loss, r.validation_loss, r.learning_rate, r.eta_s);
      return !cancel_.load();
    };
  }

  // The request's fields, each in its range (0 or empty: the node's parameter, as the .srv says).
  static void checkTrainRequest(const modex::TrainModel::Request& req) {
    if (req.kind != "forward" && req.kind != "inverse" && req.kind != "inhand") {
      throw Error("kind is " + quotedValue(req.kind) + " (expected forward, inverse or inhand)");
    }
    if (req.kind == "inhand") {
      const learn::InHandMethod m = learn::parseInHandMethod(req.method);  // unknown: lists the known ones
      if (learn::isFactorized(m) && req.hand_model.empty()) {
        throw Error("method " + req.method + " needs hand_model: the pretrained in-hand hand model file");
      }
      if (!req.task.empty() && req.task.rfind("rotate_", 0) != 0) inhandTable().task(req.task);  // XHAND: rotate_<object>
    } else if (!req.method.empty() || !req.hand_model.empty() || !req.task.empty()) {
      throw Error("method, hand_model and task are for kind inhand only");
    }
    requireInt("epochs", req.epochs, 1, kMaxEpochs, "~epochs");
    requireHidden("hidden", req.hidden);
    requirePositive("learning_rate", req.learning_rate, 1.0, "~learning_rate");
    requireInt("batch_size", req.batch_size, 1, kMaxBatch, "~batch_size");
    requireInt("horizon", req.horizon, 1, kMaxHorizon, "~horizon");
    requirePositive("discount", req.discount, 1.0, "~discount");
    requireInt("patience", req.patience, 1, kMaxPatience, "~patience");
  }

  // The external (factorized) or monolithic in-hand model from in-hand transitions.
  void trainInHand(const modex::TrainModel::Request& req, modex::TrainModel::Response& res) {
    try {
      const learn::InHandMethod method = learn::parseInHandMethod(req.method);
      TransitionSet data = !req.bags.empty() ? ros_bridge::readTransitionBags(req.bags, req.recover)
                                             : collect(req.topic, req.collect_timeout > 0 ? req.collect_timeout : 5.0);
      const std::string where = req.bags.empty() ? "topic " + req.topic : req.bags.size() == 1 ? "bag " + req.bags[0] : "the bags";
      learn::checkInHandData(data, where);  // reach transitions are refused here
      // the data say which in-hand layout: the MyoHand's simulated tasks, or the XHAND's rotation (10 Hz)
      const bool xhand = data.hand == "xhand";
      const std::string task = !req.task.empty() ? req.task : xhand ? "rotate" : "reorient8";
      if (xhand != (task.rfind("rotate", 0) == 0)) {
        throw Error("task " + quotedValue(task) + " does not fit " + data.hand +
                    " in-hand data (the XHAND's task is rotate_<object>, the MyoHand's target2, reorient8, reorient100)");
      }
      learn::InHandTrainConfig cfg = learn::defaultInHandTrainConfig(method);
      cfg.epochs = req.epochs > 0 ? req.epochs : 30;
      if (req.learning_rate > 0) cfg.learning_rate = req.learning_rate;
      if (req.batch_size > 0) cfg.batch_size = req.batch_size;
      if (req.horizon > 0) cfg.horizon = req.horizon;
      if (req.discount > 0) cfg.discount = req.discount;
      cfg.threads = threads_;
      cfg.validate();
      const std::string learner_path = req.output + ".learner";
      std::unique_ptr<learn::InHandLearner> learner;
      bool continued = false;
      if (!req.restart && std::ifstream(learner_path).good()) {
        learner = std::make_unique<learn::InHandLearner>(learn::InHandLearner::restore(learner_path));
        if (learner->info().method != method) {
          throw Error(learner_path + " is a " + learn::inhandMethodName(learner->info().method) +
                      " learner, the request asks for " + req.method + " (restart to replace it)");
        }
        continued = true;
      } else {
        std::unique_ptr<learn::InternalModel> hand;
        if (learn::isFactorized(method)) {
          checkInputFile(req.hand_model, "hand_model", static_cast<std::uintmax_t>(1) << 30);
          hand = std::make_unique<learn::InternalModel>(learn::loadModel(req.hand_model));
        }
        std::vector<int> hidden = learn::defaultInHandHidden(method, task);
        if (!req.hidden.empty()) hidden.assign(req.hidden.begin(), req.hidden.end());
        learner = std::make_unique<learn::InHandLearner>(method, task, hidden, hand.get(), cfg, xhand ? 50 : 5,
                                                         data.hand);
      }
      const learn::InHandTrainReport r =
          learner->train(data, false, [&](int epoch, int epochs, double loss, double elapsed) {
            modex::TrainProgress p;
            p.job = req.output;
            p.epoch = epoch;
            p.epochs = epochs;
            p.train_loss = loss;
            p.elapsed_s = elapsed;
            p.eta_s = elapsed / epoch * (epochs - epoch);
            progress_pub_.publish(p);
            return !cancel_.load();
          });
      learner->save(learner_path);
      learner->saveModel(req.output);
      res.success = true;
      res.epochs_run = r.epochs;
      res.validation_loss = r.validation_loss;
      res.message = "wrote " + req.output + " (in-hand " + req.method + ", " + std::to_string(data.size()) +
                    " transitions, " + std::to_string(r.epochs) + " epochs" +
                    (continued ? ", continued from " + learner_path : "") +
                    (r.stopped ? ", cancelled: the model as it stood after that epoch" : "") +
                    (xhand ? ", held-out one-step error: object u, v " + number(r.validation_object_mae_m) +
                                 " of the image, yaw (cos, sin) " + number(r.validation_axis_mae) + ")"
                           : ", held-out object error " + number(100 * r.validation_object_mae_m) + " cm)");
      ROS_INFO("trainer_node: %s", res.message.c_str());
    } catch (const std::exception& e) {
      res.message = e.what();
      ROS_ERROR("trainer_node: in-hand training failed: %s", e.what());
    }
  }

  bool onTrain(modex::TrainModel::Request& req, modex::TrainModel::Response& res) {
    res.success = false;
    try {
      checkOutputFile(req.output, "output");
      checkTrainRequest(req);
      checkSource(req.bags, req.topic, req.collect_timeout);
    } catch (const std::exception& e) {
      res.message = e.what();
      return true;
    }
    const Job job(*this, req.kind + " training", req.output);
    if (!job.busy().empty()) {
      res.message = job.busy();
      return true;
    }
    if (req.kind == "inhand") {
      trainInHand(req, res);
      return true;
    }
    try {
      const learn::ModelKind kind = learn::parseModelKind(req.kind);
      const TransitionSet data = loadData(req.bags, req.topic, req.collect_timeout, req.recover);
      learn::TrainConfig cfg = learn::defaultTrainConfig(kind, data.setting);
      // request field, else node parameter, else the default; the parameters are held to the same ranges
      cfg.epochs = req.epochs > 0 ? req.epochs : pnh_.param("epochs", cfg.epochs);
      if (!req.hidden.empty()) {
        cfg.hidden.assign(req.hidden.begin(), req.hidden.end());
      } else if (pnh_.hasParam("hidden")) {
        pnh_.getParam("hidden", cfg.hidden);
      }
      cfg.learning_rate = req.learning_rate > 0 ? req.learning_rate : pnh_.param("learning_rate", cfg.learning_rate);
      cfg.batch_size = req.batch_size > 0 ? req.batch_size : pnh_.param("batch_size", cfg.batch_size);
      cfg.horizon = req.horizon > 0 ? req.horizon : pnh_.param("horizon", cfg.horizon);
      cfg.discount = req.discount > 0 ? req.discount : pnh_.param("discount", cfg.discount);
      cfg.early_stop_patience = req.patience > 0 ? req.patience : pnh_.param("patience", cfg.early_stop_patience);
      requireInt("epochs (~epochs)", cfg.epochs, 1, kMaxEpochs);
      requireHidden("hidden (~hidden)", cfg.hidden);
      requirePositive("learning_rate (~learning_rate)", cfg.learning_rate, 1.0);
      requireInt("batch_size (~batch_size)", cfg.batch_size, 1, kMaxBatch);
      requireInt("horizon (~horizon)", cfg.horizon, 0, kMaxHorizon);
      requirePositive("discount (~discount)", cfg.discount, 1.0);
      requireInt("patience (~patience)", cfg.early_stop_patience, 1, kMaxPatience);
      cfg.threads = threads_;
      cfg.checkpoint_path = req.output + ".checkpoint";
      cfg.resume = !req.restart;
      nlohmann::json provenance = {{"bags", req.bags}, {"topic", req.bags.empty() ? req.topic : ""}};
      if (data.hand == "xhand" && data.state_dim == inhandLayout("xhand").hand_dim) provenance["state"] = "joints";
      const learn::TrainResult r = learn::train(data, cfg, provenance, progressFor(req.output));
      const bool cancelled = cancel_.load();
      learn::ModelInfo info = r.info;
      learn::Mlp net = r.net;
      learn::saveModel(req.output, info, net);
      std::remove(cfg.checkpoint_path.c_str());
      res.success = true;
      res.epochs_run = r.epochs_run;
      res.resumed_from_epoch = r.resumed_from_epoch;
      res.validation_loss = info.training.value("validation_loss", 0.0);
      res.validation_mse_m2 = info.training.value("validation_mse_m2", 0.0);
      res.sigma.assign(info.sigma.begin(), info.sigma.end());
      res.message = "wrote " + req.output + " (" + learn::modelKindName(kind) + ", " + std::to_string(data.size()) +
                    " transitions, " + std::to_string(r.epochs_run) + " epochs" +
                    (r.resumed_from_epoch ? ", resumed after epoch " + std::to_string(r.resumed_from_epoch) : "") +
                    (cancelled ? ", cancelled: the model as it stood after that epoch" : "") + ")";
      ROS_INFO("trainer_node: %s", res.message.c_str());
    } catch (const std::exception& e) {
      res.message = e.what();
      ROS_ERROR("trainer_node: training failed: %s", e.what());
    }
    return true;
  }

  bool onFineTune(modex::FineTuneModel::Request& req, modex::FineTuneModel::Response& res) {
    res.success = false;
    try {
      checkOutputFile(req.output, "output");
      checkInputFile(req.model, "model", max_model_bytes_);
      checkSource(req.bags, req.topic, req.collect_timeout);
      requireInt("samples", req.samples, 1, kMaxSamples, "1000");
      requireInt("eval_samples", req.eval_samples, 1, kMaxSamples, "500");
      requireInt("epochs", req.epochs, 1, kMaxEpochs, "30");
    } catch (const std::exception& e) {
      res.message = e.what();
      return true;
    }
    const Job job(*this, "fine-tuning", req.output);
    if (!job.busy().empty()) {
      res.message = job.busy();
      return true;
    }
    try {
      learn::InternalModel model = learn::loadModel(req.model);
      TransitionSet data = loadData(req.bags, req.topic, req.collect_timeout, false);
      if (data.hand != model.info().hand) {
        throw Error("the data are for hand '" + data.hand + "', the model for '" + model.info().hand + "'");
      }
      sortByEpisodeStep(&data);
      const size_t samples = req.samples > 0 ? req.samples : 1000;
      const size_t eval = req.eval_samples > 0 ? req.eval_samples : 500;
      if (data.size() < samples + eval) {
        throw Error("fine-tuning needs " + std::to_string(samples + eval) + " transitions (samples + eval_samples), got " +
                    std::to_string(data.size()));
      }
      // the first `samples` to fit, the last `eval` to judge; split on an episode boundary in the data order
      TransitionSet fit = data, held = data;
      fit.truncate(samples);
      held = TransitionSet();
      held.hand = data.hand;
      held.setting = data.setting;
      held.state_dim = data.state_dim;
      held.action_dim = data.action_dim;
      for (size_t i = data.size() - eval; i < data.size(); ++i) {
        held.add(data.episodes[i], data.steps[i], &data.states[i * data.state_dim], &data.actions[i * data.action_dim],
                 &data.next_states[i * data.state_dim]);
      }
      const learn::Evaluation before = learn::evaluate(model, held);
      learn::TrainConfig cfg = learn::defaultTrainConfig(model.info().kind, data.setting);
      cfg.epochs = req.epochs > 0 ? req.epochs : 30;
      cfg.learning_rate = pnh_.param("fine_tune_learning_rate", 1e-4);
      requirePositive("~fine_tune_learning_rate", cfg.learning_rate, 1.0);
      cfg.threads = threads_;
      learn::TrainResult r = learn::fineTune(model, fit, cfg, {{"bags", req.bags}}, progressFor(req.output));
      learn::InternalModel tuned(r.info, r.net);
      const learn::Evaluation after = learn::evaluate(tuned, held);
      if (!std::isfinite(before.mse_m2) || !std::isfinite(after.mse_m2)) {
        throw Error("the held-out error is not finite (before " + number(before.mse_m2) + ", after " +
                    number(after.mse_m2) + "); nothing was written");
      }
      learn::ModelInfo info = r.info;
      info.training["fine_tune_error_before"] = before.mse_m2;
      info.training["fine_tune_error_after"] = after.mse_m2;
      learn::saveModel(req.output, info, r.net);
      res.success = true;
      res.error_before = before.mse_m2;
      res.error_after = after.mse_m2;
      res.message = "wrote " + req.output + ": held-out error " + number(before.mse_m2) + " -> " + number(after.mse_m2) +
                    (cancel_.load() ? " (cancelled after epoch " + std::to_string(r.epochs_run) + ")" : "");
      if (after.mse_m2 >= before.mse_m2) {
        // written as asked, but said plainly: a planner should not take this model
        res.message += "; WARNING: the fine-tuned model predicts the held-out data worse than the original";
        ROS_WARN("trainer_node: %s", res.message.c_str());
      } else {
        ROS_INFO("trainer_node: %s", res.message.c_str());
      }
    } catch (const std::exception& e) {
      res.message = e.what();
      ROS_ERROR("trainer_node: fine-tuning failed: %s", e.what());
    }
    return true;
  }

  bool onCancel(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    std::lock_guard<std::mutex> lock(job_mutex_);
    if (!running_) {
      // nothing to stop: the flag is not left set for the next training
      res.success = false;
      res.message = "nothing is training; nothing to cancel";
      return true;
    }
    cancel_ = true;
    res.success = true;
    res.message = "cancelling " + job_what_ + " of " + quotedValue(job_output_) +
                  ": a topic collection stops now, a training after its current epoch";
    ROS_INFO("trainer_node: %s", res.message.c_str());
    return true;
  }

  ros::NodeHandle nh_, pnh_;
  int threads_ = 1;
  std::string package_root_;
  std::uintmax_t max_bag_bytes_ = 0, max_model_bytes_ = 0;
  std::mutex job_mutex_;  // guards the job fields below
  bool running_ = false;
  std::string job_what_, job_output_;
  std::time_t job_since_ = 0;
  std::atomic<bool> cancel_{false};
  ros::Publisher progress_pub_;
  std::vector<ros::ServiceServer> services_;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "trainer");
  ros::NodeHandle nh, pnh("~");
  try {
    modex::TrainerNode node(nh, pnh);
    // a training holds one thread; cancel, refusals and the collected topic's messages use the others
    ros::AsyncSpinner spinner(4);
    spinner.start();
    ros::waitForShutdown();
  } catch (const std::exception& e) {
    ROS_FATAL("trainer_node: %s", e.what());
    return 1;
  }
  return 0;
}
