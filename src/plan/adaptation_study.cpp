#include "modex/plan/adaptation_study.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "modex/core/error.h"

namespace modex::plan {

namespace {

int actuatorIndex(const HandDescription& hand, const std::string& name) {
  for (size_t i = 0; i < hand.actuators.size(); ++i) {
    if (hand.actuators[i] == name) return static_cast<int>(i);
  }
  std::ostringstream known;
  for (size_t i = 0; i < hand.actuators.size(); ++i) known << (i ? ", " : "") << hand.actuators[i];
  throw Error("hand '" + hand.name + "' has no actuator '" + name + "' (known: " + known.str() + ")");
}

double rmsMillimetres(learn::InternalModel& model, const TransitionSet& data) {
  return 1000.0 * std::sqrt(learn::evaluate(model, data, 1).mse_m2);
}

}  // namespace

std::vector<AdaptationScenario> adaptationScenarios(const HandDescription& hand, const std::vector<std::string>& broken,
                                                    const std::vector<double>& fatigue_levels,
                                                    const std::vector<std::string>& fatigue_group) {
  std::vector<AdaptationScenario> out;
  std::vector<int> broken_ids;
  if (broken.empty()) {
    const int n = hand.action_dim;
    for (int k = 0; k < 4; ++k) broken_ids.push_back(static_cast<int>(std::lround((k + 0.5) * n / 4.0 - 0.5)));
  } else {
    for (const auto& name : broken) broken_ids.push_back(actuatorIndex(hand, name));
  }
  for (int id : broken_ids) out.push_back({"broken " + hand.actuators[id], FaultKind::kBroken, {id}, 0.0});
  std::vector<int> group;
  for (const auto& name : fatigue_group) group.push_back(actuatorIndex(hand, name));
  if (group.empty()) {
    for (int i = 0; i < hand.action_dim; ++i) group.push_back(i);
  }
  for (double level : fatigue_levels) {
    if (!(level >= 0.0 && level <= 1.0)) {
      throw Error("fatigue level " + std::to_string(level) + " is not in [0, 1] (the command's factor)");
    }
    std::ostringstream name;
    name << "fatigue " << level << (fatigue_group.empty() ? " (all)" : " (group)");
    out.push_back({name.str(), FaultKind::kFatigue, group, level});
  }
  return out;
}

TransitionSet exploreWithFault(std::shared_ptr<const SimModel> model, const AdaptationScenario& scenario,
                               const AdaptationConfig& config, int count, std::uint64_t seed) {
  if (count <= 0) throw Error("adaptation: sample counts must be > 0");
  SimHand hand(model);
  for (int id : scenario.actuators) hand.setFault(id, scenario.kind, scenario.scale);  // range-checked there
  const auto& d = model->description();
  TransitionSet out;
  out.hand = d.name;
  out.setting = config.setting;
  out.state_dim = d.state_dim;
  out.action_dim = d.action_dim;
  ExploreConfig ec;
  ec.setting = config.setting;
  ec.episode_length = config.episode_length;
  ec.seed = seed;
  for (int e = 0; static_cast<int>(out.size()) < count; ++e) exploreEpisode(hand, ec, e, &out);
  out.truncate(static_cast<size_t>(count));
  return out;
}

AdaptationCurve runAdaptationScenario(std::shared_ptr<const SimModel> sim, learn::InternalModel& model,
                                      const TransitionSet& healthy_eval, const AdaptationScenario& scenario,
                                      const AdaptationConfig& cfg) {
  if (model.info().kind != learn::ModelKind::kForward) throw Error("adaptation: the model must be a forward model");
  if (cfg.finetune_epochs < 1) throw Error("adaptation: finetune_epochs must be >= 1");
  AdaptationCurve c;
  c.scenario = scenario;
  // fine-tune and evaluation data from streams of their own, disjoint from each other's
  const TransitionSet fit = exploreWithFault(sim, scenario, cfg, cfg.finetune_samples, cfg.seed * 2 + 1000001);
  const TransitionSet eval = exploreWithFault(sim, scenario, cfg, cfg.eval_samples, cfg.seed * 2 + 2000003);
  c.healthy_error_mm = rmsMillimetres(model, healthy_eval);
  c.unchanged_error_mm = rmsMillimetres(model, eval);

  learn::TrainConfig tc = learn::defaultTrainConfig(learn::ModelKind::kForward, cfg.setting);
  tc.epochs = cfg.finetune_epochs;
  tc.early_stop_patience = cfg.finetune_epochs + 1;  // every epoch of the curve is run
  tc.seed = cfg.seed;
  tc.threads = cfg.threads;
  const auto t0 = std::chrono::steady_clock::now();
  learn::fineTune(model, fit, tc, {{"fault", scenario.name}}, [&](const learn::EpochReport& r) {
    learn::InternalModel now(model.info(), r.net);  // the fine-tuned copy's net, the model's normaliser
    c.epoch_error_mm.push_back(rmsMillimetres(now, eval));
    return true;
  });
  c.finetune_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return c;
}

}  // namespace modex::plan
