// `modex eval adaptation --online`: per hand and fault scenario, a stream of
// targets reached by MoDex on a hand that is not reset between them; the fault is
// injected after --fault-after targets; once with online adaptation (the
// OnlineAdapter of planner_node's ~adapt) and once without. The targets are drawn
// from exploration under the fault, so the faulty hand can reach every one of
// them (a fatigued position servo cannot reach the whole healthy range).
// Rows per block of targets go to <out>/adaptation_online.csv as each run
// finishes; a rerun skips the runs already there. `--through ros` runs each
// stream through ROS instead (launch/adaptation_online.launch: sim_hand_node in
// lockstep, planner_node with ~adapt, online_adaptation_study_node driving
// ~reach and set_fault), rows to <out>/adaptation_online_ros.csv.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "cli_args.h"
#include "modex/core/threads.h"
#include "modex/plan/online_study.h"
#include "modex/plan/reach_eval.h"

namespace fs = std::filesystem;

namespace modex::cli {

namespace {

fs::path healthyModelPath(const HandDescription& hand, Setting setting, learn::ModelKind kind, std::uint64_t seed,
                          const fs::path& out) {
  return out / "models" /
         ("online_" + hand.name + "_" + settingName(setting) + "_" + learn::modelKindName(kind) + "_s" +
          std::to_string(seed) + ".modex");
}

// Healthy forward and inverse models: trained once into <out>/models (not committed), reused after.
plan::ModelSet healthyModels(const Args& args, const HandDescription& hand, std::shared_ptr<const SimModel> sim,
                             Setting setting, std::uint64_t seed, const fs::path& out) {
  plan::ModelSet set;
  set.simulator = sim;
  TransitionSet data;
  for (auto kind : {learn::ModelKind::kForward, learn::ModelKind::kInverse}) {
    const fs::path path = healthyModelPath(hand, setting, kind, seed, out);
    if (!fs::exists(path)) {
      if (data.size() == 0) {
        ExploreConfig ec;
        ec.setting = setting;
        ec.transitions = static_cast<int>(args.number("train-transitions", 10000));
        ec.seed = seed;
        ec.threads = checkedThreadCount(args.number("explore-threads", 2), "--explore-threads");
        data = explore(sim, ec);
      }
      learn::TrainConfig tc = learn::defaultTrainConfig(kind, setting);
      tc.epochs = static_cast<int>(args.number("epochs", 60));
      tc.learning_rate = args.number("learning-rate", 1e-3);
      tc.seed = seed;
      const auto t0 = std::chrono::steady_clock::now();
      const learn::TrainResult r = learn::train(data, tc, {{"explore_seed", seed}, {"study", "adaptation_online"}});
      fs::create_directories(path.parent_path());
      learn::ModelInfo info = r.info;
      learn::Mlp net = r.net;
      learn::saveModel(path.string(), info, net);
      std::printf("online adaptation %s: %s model trained on %zu transitions, %d epochs, %.1f min\n", hand.name.c_str(),
                  learn::modelKindName(kind).c_str(), data.size(), r.epochs_run,
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60);
    }
    auto m = std::make_shared<learn::InternalModel>(learn::loadModel(path.string()));
    m->checkFor(hand, kind, path.string());
    (kind == learn::ModelKind::kForward ? set.forward : set.inverse) = m;
  }
  return set;
}

// One stream through ROS: roslaunch adaptation_online.launch (it ends when the driver has
// written its rows); the CSV must then hold the run.
void runThroughRos(const HandDescription& hand, Setting setting, const plan::AdaptationScenario& s, bool adapt,
                   const plan::OnlineStudyConfig& cfg, int count, std::uint64_t seed, const fs::path& out,
                   const fs::path& csv, const std::string& key) {
  const auto quoted = [](const std::string& v) { return "'" + v + "'"; };
  std::ostringstream cmd;
  cmd << "roslaunch modex adaptation_online.launch"
      << " hand:=" << hand.name << " setting:=" << settingName(setting) << " scenario:=" << quoted(s.name)
      << " adapt:=" << (adapt ? "true" : "false")
      << " forward:=" << quoted(fs::absolute(healthyModelPath(hand, setting, learn::ModelKind::kForward, seed, out)))
      << " inverse:=" << quoted(fs::absolute(healthyModelPath(hand, setting, learn::ModelKind::kInverse, seed, out)))
      << " output:=" << quoted(csv.string()) << " targets:=" << count << " fault_after:=" << cfg.fault_after
      << " block:=" << cfg.block << " steps:=" << cfg.max_steps << " seed:=" << seed
      << " calibration_steps:=" << cfg.adaptation.calibration_steps << " finetune_epochs:=" << cfg.adaptation.epochs
      << " finetune_learning_rate:=" << cfg.adaptation.learning_rate << " min_samples:=" << cfg.adaptation.min_samples
      << " refit_every:=" << cfg.adaptation.refit_every << " refine_until:=" << cfg.adaptation.refine_until;
  std::printf("online adaptation %s %s, adaptation %s, through ROS: %s\n", hand.name.c_str(), s.name.c_str(),
              adapt ? "on" : "off", cmd.str().c_str());
  std::fflush(stdout);
  const int rc = std::system(cmd.str().c_str());
  if (!csvRowKeys(csv, plan::onlineStudyKeyColumns()).count(key)) {
    throw Error("the run through ROS (" + key + ") wrote no rows to " + csv.string() + " (roslaunch exit status " +
                std::to_string(rc) + "; is the workspace sourced and the package built?)");
  }
}

}  // namespace

int evalOnlineAdaptation(const Args& args) {
  const fs::path out = args.get("out", "docs/results");
  const auto hands = splitList(args.get("hand", "allegro"));
  const Setting setting = parseSetting(args.get("setting", "quasi_static"));
  const std::uint64_t seed = static_cast<std::uint64_t>(args.number("seed", 0));
  const int count = static_cast<int>(args.number("targets", 400));
  plan::OnlineStudyConfig cfg;
  cfg.setting = setting;
  cfg.fault_after = static_cast<int>(args.number("fault-after", 150));
  cfg.block = static_cast<int>(args.number("block", 25));
  cfg.max_steps = static_cast<int>(args.number("steps", setting == Setting::kQuasiStatic ? 3 : 50));
  cfg.seed = seed;
  cfg.adaptation.seed = seed;
  cfg.adaptation.epochs = static_cast<int>(args.number("finetune-epochs", cfg.adaptation.epochs));
  cfg.adaptation.learning_rate = args.number("finetune-learning-rate", 1e-3);
  cfg.adaptation.min_samples = static_cast<int>(args.number("min-samples", cfg.adaptation.min_samples));
  cfg.adaptation.refit_every = static_cast<int>(args.number("refit-every", cfg.adaptation.refit_every));
  cfg.adaptation.calibration_steps = static_cast<int>(args.number("calibration-steps", 100));
  cfg.fine_tune_steps = static_cast<int>(args.number("fine-tune-steps", cfg.fine_tune_steps));
  if (cfg.fine_tune_steps < 0) throw Error("--fine-tune-steps must be >= 0 (0: never wait for a fine-tune)");
  cfg.adaptation.refine_until = static_cast<int>(args.number("refine-until", cfg.adaptation.refine_until));
  cfg.adaptation.validate();
  if (count <= cfg.fault_after) throw Error("--targets must be more than --fault-after");
  std::vector<std::string> broken = splitList(args.get("broken", ""));
  std::vector<double> fatigue;
  for (const auto& x : splitList(args.get("fatigue", "0.6,0.4"))) fatigue.push_back(std::stod(x));
  std::vector<HandDescription> descs;
  for (const auto& h : hands) {
    descs.push_back(loadHand(h));
    plan::adaptationScenarios(descs.back(), broken, fatigue, {});  // checked before anything runs
  }

  const std::string through = args.get("through", "process");
  if (through != "process" && through != "ros") throw Error("--through is '" + through + "' (expected process or ros)");
  const bool ros = through == "ros";

  fs::create_directories(out);
  const fs::path csv = fs::absolute(out / (ros ? "adaptation_online_ros.csv" : "adaptation_online.csv"));
  if (!fs::exists(csv)) std::ofstream(csv) << plan::kOnlineStudyCsvHeader << "\n";
  const std::set<std::string> done = csvRowKeys(csv, plan::onlineStudyKeyColumns());
  for (const HandDescription& hand : descs) {
    auto sim = SimModel::load(hand);
    cfg.planner = plan::PlannerConfig::defaults(setting, hand.name);
    cfg.planner.threads = 1;  // the other core fine-tunes
    plan::ModelSet models;
    for (const auto& s : plan::adaptationScenarios(hand, broken, fatigue, {})) {
      std::vector<torch::Tensor> targets;  // the same stream with and without adaptation
      for (bool adapt : {false, true}) {
        const std::string key = plan::onlineStudyRunKey(hand.name, setting, s.name, adapt, seed);
        if (done.count(key)) continue;
        if (!models.forward) models = healthyModels(args, hand, sim, setting, seed, out);
        const auto t0 = std::chrono::steady_clock::now();
        if (ros) {
          runThroughRos(hand, setting, s, adapt, cfg, count, seed, out, csv, key);
          continue;
        }
        if (targets.empty()) targets = plan::targetsUnderFault(sim, s, setting, count, seed);
        cfg.adapt = adapt;
        const plan::OnlineStudyRun run = plan::runOnlineStudy(sim, models, s, targets, cfg);
        std::ofstream(csv, std::ios::app) << plan::onlineStudyCsvRows(hand.name, setting, s.name, adapt, run, seed);
        std::printf("online adaptation %s %s, adaptation %s: %s (%.1f min, fine-tunes %.0f s)\n", hand.name.c_str(),
                    s.name.c_str(), adapt ? "on" : "off", plan::describeOnlineStudy(run, cfg.fault_after).c_str(),
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60, run.fine_tune_s);
        std::fflush(stdout);
      }
    }
  }
  std::printf("eval adaptation --online: rows in %s\n", csv.c_str());
  return 0;
}

}  // namespace modex::cli

namespace modex::cli {

// `modex eval adaptation --reach`: what the faults do to reaching. Per hand, setting
// and scenario, MoDex reaches the same targets (drawn from exploration under the
// fault) on the healthy hand with the healthy models, on the faulty hand with the
// healthy models, and on the faulty hand with models fine-tuned on 1,000
// transitions gathered under the fault (the paper's adaptation procedure, 30
// epochs). Rows to <out>/adaptation_reach.csv; a rerun skips the scenarios there.
int evalReachUnderFaults(const Args& args) {
  const fs::path out = args.get("out", "docs/results");
  const auto hands = splitList(args.get("hand", "allegro,shadow,myohand"));
  const Setting setting = parseSetting(args.get("setting", "quasi_static"));
  const std::uint64_t seed = static_cast<std::uint64_t>(args.number("seed", 0));
  const int episodes = static_cast<int>(args.number("episodes", 50));
  const int finetune_samples = static_cast<int>(args.number("finetune-samples", 1000));
  const int finetune_epochs = static_cast<int>(args.number("finetune-epochs", 30));
  if (episodes < 1 || finetune_samples < 100 || finetune_epochs < 1) {
    throw Error("--episodes must be >= 1, --finetune-samples >= 100, --finetune-epochs >= 1");
  }
  std::vector<std::string> broken = splitList(args.get("broken", ""));
  std::vector<double> fatigue;
  for (const auto& x : splitList(args.get("fatigue", "0.8,0.6,0.4,0.2"))) fatigue.push_back(std::stod(x));
  std::vector<HandDescription> descs;
  for (const auto& h : hands) {
    descs.push_back(loadHand(h));
    plan::adaptationScenarios(descs.back(), broken, fatigue, {});
  }
  fs::create_directories(out);
  const fs::path csv = out / "adaptation_reach.csv";
  if (!fs::exists(csv)) std::ofstream(csv) << "hand,setting,scenario,condition,episodes,success,error_mm,seed\n";
  const std::set<std::string> done = csvRowKeys(csv, {0, 1, 2, 7});  // hand|setting|scenario|seed
  for (const HandDescription& hand : descs) {
    auto sim = SimModel::load(hand);
    plan::ModelSet healthy;
    plan::PlannerConfig pc = plan::PlannerConfig::defaults(setting, hand.name);
    pc.threads = checkedThreadCount(args.number("threads", 2), "--threads");
    for (const auto& s : plan::adaptationScenarios(hand, broken, fatigue, {})) {
      if (done.count(hand.name + "|" + settingName(setting) + "|" + s.name + "|" + std::to_string(seed))) continue;
      if (!healthy.forward) healthy = healthyModels(args, hand, sim, setting, seed, out);
      const auto t0 = std::chrono::steady_clock::now();
      plan::AdaptationConfig ac;
      ac.setting = setting;
      const std::vector<torch::Tensor> targets = plan::targetsUnderFault(sim, s, setting, episodes, seed);
      const TransitionSet fit = plan::exploreWithFault(sim, s, ac, finetune_samples, seed * 2 + 1000001);
      plan::ModelSet tuned = healthy;
      for (auto kind : {learn::ModelKind::kForward, learn::ModelKind::kInverse}) {
        learn::TrainConfig tc = learn::defaultTrainConfig(kind, setting);
        tc.epochs = finetune_epochs;
        tc.early_stop_patience = finetune_epochs + 1;
        tc.seed = seed;
        auto& m = kind == learn::ModelKind::kForward ? tuned.forward : tuned.inverse;
        const learn::TrainResult r = learn::fineTune(*m, fit, tc, {{"fault", s.name}});
        m = std::make_shared<learn::InternalModel>(r.info, r.net);
      }
      plan::ReachEvalConfig healthy_eval;
      healthy_eval.episodes = episodes;
      healthy_eval.seed = seed;
      plan::ReachEvalConfig faulty_eval = healthy_eval;
      for (int id : s.actuators) faulty_eval.faults.push_back({id, s.kind, s.scale});
      struct Condition {
        const char* name;
        const plan::ModelSet* models;
        const plan::ReachEvalConfig* eval;
      };
      std::ofstream f(csv, std::ios::app);
      std::string line;
      for (const Condition& c : {Condition{"healthy", &healthy, &healthy_eval},
                                 Condition{"faulty_original", &healthy, &faulty_eval},
                                 Condition{"faulty_finetuned", &tuned, &faulty_eval}}) {
        const plan::ReachSummary r =
            plan::evaluateReach(hand, setting, plan::Method::kModex, pc, *c.models, targets, *c.eval);
        char buf[256];
        std::snprintf(buf, sizeof buf, "%s,%s,%s,%s,%d,%.3f,%.2f,%llu", hand.name.c_str(), settingName(setting).c_str(),
                      s.name.c_str(), c.name, episodes, r.success_rate / 100, 10 * r.reach_error_cm,
                      static_cast<unsigned long long>(seed));
        f << buf << "\n";
        char msg[160];
        std::snprintf(msg, sizeof msg, " %s %.0f %% (%.1f mm)", c.name, r.success_rate, 10 * r.reach_error_cm);
        line += msg;
      }
      std::printf("reach under faults %s %s %s:%s (%.1f min)\n", hand.name.c_str(), settingName(setting).c_str(),
                  s.name.c_str(), line.c_str(),
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60);
      std::fflush(stdout);
    }
  }
  std::printf("eval adaptation --reach: rows in %s\n", csv.c_str());
  return 0;
}

}  // namespace modex::cli
