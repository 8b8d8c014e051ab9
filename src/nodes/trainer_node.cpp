// trainer_node: trains internal models on request.
//   ~train      (modex/TrainModel)    forward or inverse model from bags or a topic
//   ~fine_tune  (modex/FineTuneModel) the adaptation study: a model refit after a fault
//   ~cancel     (std_srvs/Trigger)    stop the running training after its epoch
//   ~progress   (modex/TrainProgress) one message per epoch
// A training blocks its caller and is checkpointed every epoch; called again
// with the same output after a kill, it resumes. The node keeps serving
// (cancel, and a clear "busy" to a second training) meanwhile.
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <atomic>
#include <filesystem>
#include <mutex>

#include "modex/FineTuneModel.h"
#include "modex/TrainModel.h"
#include "modex/TrainProgress.h"
#include "modex/core/error.h"
#include "modex/learn/trainer.h"
#include "modex/ros/transition_bag.h"

namespace fs = std::filesystem;

namespace modex {

class TrainerNode {
 public:
  TrainerNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : nh_(nh), pnh_(pnh) {
    threads_ = pnh.param("threads", 1);
    progress_pub_ = pnh.advertise<modex::TrainProgress>("progress", 100);
    services_.push_back(pnh.advertiseService("train", &TrainerNode::onTrain, this));
    services_.push_back(pnh.advertiseService("fine_tune", &TrainerNode::onFineTune, this));
    services_.push_back(pnh.advertiseService("cancel", &TrainerNode::onCancel, this));
    ROS_INFO("trainer_node: ready (%s)", pnh.resolveName("train").c_str());
  }

 private:
  // Transitions from a topic until `quiet` seconds pass without one.
  TransitionSet collect(const std::string& topic, double quiet) {
    TransitionSet data;
    std::mutex m;
    std::string error;
    ros::Time last = ros::Time::now();
    ros::NodeHandle nh;
    ros::Subscriber sub = nh.subscribe<modex::Transition>(topic, 10000, [&](const modex::Transition::ConstPtr& t) {
      std::lock_guard<std::mutex> lock(m);
      last = ros::Time::now();
      if (!error.empty()) return;
      try {
        ros_bridge::appendMessage(*t, &data, "topic " + topic);
      } catch (const Error& e) {
        error = e.what();
      }
    });
    ROS_INFO("trainer_node: collecting transitions from %s", sub.getTopic().c_str());
    while (ros::ok()) {
      ros::WallDuration(0.05).sleep();
      std::lock_guard<std::mutex> lock(m);
      if ((ros::Time::now() - last).toSec() > quiet) break;
    }
    sub.shutdown();
    if (!error.empty()) throw Error(error);
    if (data.size() == 0) throw Error("no transitions arrived on " + topic + " within " + std::to_string(quiet) + " s");
    return data;
  }

  TransitionSet loadData(const std::vector<std::string>& bags, const std::string& topic, double timeout, bool recover) {
    if (!bags.empty()) return ros_bridge::readTransitionBags(bags, recover);
    if (topic.empty()) throw Error("give bags or a topic to collect transitions from");
    return collect(topic, timeout > 0 ? timeout : 5.0);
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
      return !cancel_.exchange(false);
    };
  }

  static void checkOutput(const std::string& output) {
    if (output.empty()) throw Error("output (the model file to write) is empty");
    const fs::path dir = fs::path(output).has_parent_path() ? fs::path(output).parent_path() : fs::path(".");
    if (!fs::is_directory(dir)) throw Error("output folder " + dir.string() + " does not exist");
  }

  bool onTrain(modex::TrainModel::Request& req, modex::TrainModel::Response& res) {
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    res.success = false;
    if (!busy.owns_lock()) {
      res.message = "busy: another training is running";
      return true;
    }
    try {
      checkOutput(req.output);
      const learn::ModelKind kind = learn::parseModelKind(req.kind.empty() ? "forward" : req.kind);
      const TransitionSet data = loadData(req.bags, req.topic, req.collect_timeout, req.recover);
      learn::TrainConfig cfg = learn::defaultTrainConfig(kind, data.setting);
      // request field, else node parameter, else the default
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
      cfg.threads = threads_;
      cfg.checkpoint_path = req.output + ".checkpoint";
      cfg.resume = !req.restart;
      nlohmann::json provenance = {{"bags", req.bags}, {"topic", req.bags.empty() ? req.topic : ""}};
      const learn::TrainResult r = learn::train(data, cfg, provenance, progressFor(req.output));
      learn::ModelInfo info = r.info;
      learn::Mlp net = r.net;
      learn::saveModel(req.output, info, net);
      fs::remove(cfg.checkpoint_path);
      res.success = true;
      res.epochs_run = r.epochs_run;
      res.resumed_from_epoch = r.resumed_from_epoch;
      res.validation_loss = info.training.value("validation_loss", 0.0);
      res.validation_mse_m2 = info.training.value("validation_mse_m2", 0.0);
      res.sigma.assign(info.sigma.begin(), info.sigma.end());
      res.message = "wrote " + req.output + " (" + learn::modelKindName(kind) + ", " + std::to_string(data.size()) +
                    " transitions, " + std::to_string(r.epochs_run) + " epochs" +
                    (r.resumed_from_epoch ? ", resumed after epoch " + std::to_string(r.resumed_from_epoch) : "") + ")";
      ROS_INFO("trainer_node: %s", res.message.c_str());
    } catch (const std::exception& e) {
      res.message = e.what();
      ROS_ERROR("trainer_node: training failed: %s", e.what());
    }
    return true;
  }

  bool onFineTune(modex::FineTuneModel::Request& req, modex::FineTuneModel::Response& res) {
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    res.success = false;
    if (!busy.owns_lock()) {
      res.message = "busy: another training is running";
      return true;
    }
    try {
      checkOutput(req.output);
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
      cfg.threads = threads_;
      learn::TrainResult r = learn::fineTune(model, fit, cfg, {{"bags", req.bags}}, progressFor(req.output));
      learn::InternalModel tuned(r.info, r.net);
      const learn::Evaluation after = learn::evaluate(tuned, held);
      learn::ModelInfo info = r.info;
      info.training["fine_tune_error_before"] = before.mse_m2;
      info.training["fine_tune_error_after"] = after.mse_m2;
      learn::saveModel(req.output, info, r.net);
      res.success = true;
      res.error_before = before.mse_m2;
      res.error_after = after.mse_m2;
      res.message = "wrote " + req.output + ": held-out error " + std::to_string(before.mse_m2) + " -> " +
                    std::to_string(after.mse_m2);
      ROS_INFO("trainer_node: %s", res.message.c_str());
    } catch (const std::exception& e) {
      res.message = e.what();
      ROS_ERROR("trainer_node: fine-tuning failed: %s", e.what());
    }
    return true;
  }

  bool onCancel(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    cancel_ = true;
    res.success = true;
    res.message = "the running training stops after its current epoch";
    return true;
  }

  ros::NodeHandle nh_, pnh_;
  int threads_ = 1;
  std::mutex busy_;
  std::atomic<bool> cancel_{false};
  ros::Publisher progress_pub_;
  std::vector<ros::ServiceServer> services_;
};

}  // namespace modex

int main(int argc, char** argv) {
  ros::init(argc, argv, "trainer");
  ros::NodeHandle nh, pnh("~");
  modex::TrainerNode node(nh, pnh);
  ros::AsyncSpinner spinner(3);  // a training blocks one thread; cancel and refusals use the others
  spinner.start();
  ros::waitForShutdown();
  return 0;
}
