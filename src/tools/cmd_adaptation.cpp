// `modex eval adaptation` (the paper's Fig. 4(b)): per hand, a forward model trained
// on healthy random exploration, then per fault scenario the prediction error
// before the fault, right after it, and after each fine-tune epoch on 1,000
// samples gathered under it (500 more to evaluate). Rows go to
// <out>/adaptation.csv as each scenario finishes; a rerun skips the scenarios
// already there, so the study resumes scenario by scenario.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "cli_args.h"
#include "modex/core/threads.h"
#include "modex/plan/adaptation_study.h"

namespace fs = std::filesystem;

namespace modex::cli {

namespace {

const char* kAdaptationHeader =
    "hand,setting,scenario,kind,actuators,scale,epoch,error_mm,finetune_samples,eval_samples,train_transitions,seed";

std::vector<double> numberList(const std::string& s, const std::string& option) {
  std::vector<double> out;
  for (const auto& item : splitList(s)) {
    try {
      size_t used = 0;
      out.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw Error("option --" + option + " expects numbers separated by commas, got '" + item + "'");
    }
  }
  return out;
}

// The healthy model of a hand: trained once into <out>/models (not committed), reused after.
learn::InternalModel healthyModel(const Args& args, const HandDescription& hand, std::shared_ptr<const SimModel> sim,
                                  Setting setting, std::uint64_t seed, const fs::path& out, long* transitions) {
  const fs::path path = args.get("model", (out / "models" / ("adaptation_" + hand.name + "_" + settingName(setting) +
                                                             "_s" + std::to_string(seed) + ".modex"))
                                              .string());
  if (fs::exists(path)) {
    learn::InternalModel m = learn::loadModel(path.string());
    if (m.info().hand != hand.name || m.info().kind != learn::ModelKind::kForward || m.info().setting != setting) {
      throw Error(path.string() + " is not a " + settingName(setting) + " forward model of hand '" + hand.name + "'");
    }
    *transitions = m.info().provenance.value("transitions", 0L);
    std::printf("adaptation %s: healthy model %s (%ld transitions)\n", hand.name.c_str(), path.c_str(), *transitions);
    return m;
  }
  ExploreConfig ec;
  ec.setting = setting;
  ec.transitions = static_cast<int>(args.number("train-transitions", 10000));
  ec.seed = seed;
  ec.threads = checkedThreadCount(args.number("explore-threads", 2), "--explore-threads");
  const auto t0 = std::chrono::steady_clock::now();
  const TransitionSet data = explore(sim, ec);
  learn::TrainConfig tc = learn::defaultTrainConfig(learn::ModelKind::kForward, setting);
  tc.epochs = static_cast<int>(args.number("epochs", tc.epochs));
  tc.seed = seed;
  tc.threads = checkedThreadCount(args.number("threads", 1), "--threads");
  const learn::TrainResult r = learn::train(data, tc, {{"explore_seed", seed}, {"study", "adaptation"}});
  fs::create_directories(path.parent_path());
  learn::ModelInfo info = r.info;
  learn::Mlp net = r.net;
  learn::saveModel(path.string(), info, net);
  *transitions = static_cast<long>(data.size());
  std::printf("adaptation %s: healthy model trained on %zu transitions, %d epochs, in %.1f min -> %s\n",
              hand.name.c_str(), data.size(), r.epochs_run,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60, path.c_str());
  return learn::loadModel(path.string());
}

}  // namespace

int evalAdaptation(const Args& args) {
  const fs::path out = args.get("out", "docs/results");
  const auto hands = splitList(args.get("hand", "myohand,shadow,allegro"));
  const Setting setting = parseSetting(args.get("setting", "quasi_static"));
  const std::uint64_t seed = static_cast<std::uint64_t>(args.number("seed", 0));
  plan::AdaptationConfig cfg;
  cfg.setting = setting;
  cfg.finetune_samples = static_cast<int>(args.number("finetune-samples", 1000));
  cfg.eval_samples = static_cast<int>(args.number("eval-samples", 500));
  cfg.finetune_epochs = static_cast<int>(args.number("finetune-epochs", 30));
  cfg.seed = seed;
  cfg.threads = checkedThreadCount(args.number("threads", 1), "--threads");
  const std::vector<double> fatigue = numberList(args.get("fatigue", "0.8,0.6,0.4,0.2"), "fatigue");
  const auto broken = splitList(args.get("broken", ""));
  const auto group = splitList(args.get("fatigue-group", ""));
  // every hand and its scenarios are checked before anything runs
  std::vector<HandDescription> descs;
  for (const auto& h : hands) {
    descs.push_back(loadHand(h));
    plan::adaptationScenarios(descs.back(), broken, fatigue, group);
  }

  fs::create_directories(out);
  const fs::path csv = out / "adaptation.csv";
  if (!fs::exists(csv)) std::ofstream(csv) << kAdaptationHeader << "\n";
  const std::set<std::string> done = csvRowKeys(csv, {0, 1, 2, 11});  // hand|setting|scenario|seed
  for (const HandDescription& hand : descs) {
    auto sim = SimModel::load(hand);
    const auto scenarios = plan::adaptationScenarios(hand, broken, fatigue, group);
    bool all_done = true;
    for (const auto& s : scenarios) {
      all_done = all_done && done.count(hand.name + "|" + settingName(setting) + "|" + s.name + "|" + std::to_string(seed));
    }
    if (all_done) {
      std::printf("adaptation %s: every scenario is in %s\n", hand.name.c_str(), csv.c_str());
      continue;
    }
    long train_transitions = 0;
    learn::InternalModel model = healthyModel(args, hand, sim, setting, seed, out, &train_transitions);
    ExploreConfig ec;
    ec.setting = setting;
    ec.transitions = cfg.eval_samples;
    ec.seed = seed + 7777;  // healthy evaluation data, not the training data
    const TransitionSet healthy_eval = explore(sim, ec);
    for (const auto& s : scenarios) {
      const std::string key = hand.name + "|" + settingName(setting) + "|" + s.name + "|" + std::to_string(seed);
      if (done.count(key)) continue;
      const plan::AdaptationCurve c = plan::runAdaptationScenario(sim, model, healthy_eval, s, cfg);
      std::ostringstream ids;
      for (size_t i = 0; i < s.actuators.size(); ++i) ids << (i ? " " : "") << hand.actuators[s.actuators[i]];
      const std::string act = s.actuators.size() == static_cast<size_t>(hand.action_dim) ? "all" : ids.str();
      std::ofstream f(csv, std::ios::app);
      auto row = [&](int epoch, double err) {
        char buf[512];
        std::snprintf(buf, sizeof buf, "%s,%s,%s,%s,%s,%.2f,%d,%.4f,%d,%d,%ld,%llu", hand.name.c_str(),
                      settingName(setting).c_str(), s.name.c_str(), s.kind == FaultKind::kBroken ? "broken" : "fatigue",
                      act.c_str(), s.scale, epoch, err, cfg.finetune_samples, cfg.eval_samples, train_transitions,
                      static_cast<unsigned long long>(seed));
        f << buf << "\n";
      };
      row(-1, c.healthy_error_mm);
      row(0, c.unchanged_error_mm);
      for (size_t e = 0; e < c.epoch_error_mm.size(); ++e) row(static_cast<int>(e + 1), c.epoch_error_mm[e]);
      std::printf("adaptation %s %s: healthy %.2f mm, after the fault %.2f mm, fine-tuned %.2f mm after %zu epochs "
                  "(%.0f s)\n",
                  hand.name.c_str(), s.name.c_str(), c.healthy_error_mm, c.unchanged_error_mm,
                  c.epoch_error_mm.empty() ? 0.0 : c.epoch_error_mm.back(), c.epoch_error_mm.size(), c.finetune_s);
      std::fflush(stdout);
    }
  }
  std::printf("eval adaptation: rows in %s\n", csv.c_str());
  return 0;
}

}  // namespace modex::cli
