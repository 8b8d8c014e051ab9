// The reach study's model-free cells: SAC, and SAR (a SAC play phase, synergies
// from its actions, then SAC on synergies + direct actions). See model_free_cell.h.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>

#include "model_free_cell.h"
#include "modex/core/error.h"
#include "modex/plan/parallel.h"
#include "modex/rl/policy_file.h"
#include "modex/rl/reach_task.h"
#include "modex/rl/sac_run.h"
#include "modex/rl/synergies.h"

namespace fs = std::filesystem;

namespace modex::cli {

bool isModelFreeMethod(const std::string& name) { return name == "sac" || name == "sar"; }

namespace {

rl::SacConfig sacConfigFrom(const Args& args) {
  rl::SacConfig c;  // SB3's defaults
  c.learning_rate = args.number("rl-lr", c.learning_rate);
  c.batch_size = static_cast<int>(args.number("rl-batch", c.batch_size));
  c.learning_starts = static_cast<long>(args.number("rl-learning-starts", c.learning_starts));
  c.gamma = args.number("rl-gamma", c.gamma);
  return c;
}

void log(const std::string& tag, const std::string& line) {
  std::printf("[%s] %s\n", tag.c_str(), line.c_str());
  std::fflush(stdout);
}

// Deterministic actions of the play policy on `episodes` training episodes.
Eigen::MatrixXf recordActions(rl::ReachTask& task, rl::SacAgent& agent, int episodes, std::uint64_t seed,
                              long* steps) {
  std::vector<std::vector<float>> rows;
  for (int e = 0; e < episodes; ++e) {
    std::vector<float> o = task.reset(seed + static_cast<std::uint64_t>(e));
    for (;;) {
      const auto a = agent.act(o, true);
      rows.push_back(a);
      const rl::EnvStep s = task.step(a);
      ++*steps;
      o = s.observation;
      if (s.terminal || s.truncated) break;
    }
  }
  Eigen::MatrixXf m(rows.size(), task.actionDim());
  for (size_t i = 0; i < rows.size(); ++i) {
    for (int k = 0; k < task.actionDim(); ++k) m(i, k) = rows[i][k];
  }
  return m;
}

void appendCurve(std::ofstream& out, const std::string& phase, long offset, const std::vector<rl::CurvePoint>& curve) {
  for (rl::CurvePoint p : curve) {
    p.steps += offset;
    out << phase << "," << rl::curveCsvRow(p) << "\n";
  }
}

}  // namespace

ModelFreeCellResult runModelFreeCell(const Args& args, const HandDescription& hand, std::shared_ptr<const SimModel> sim,
                                     Setting setting, const TransitionSet& data,
                                     const std::vector<torch::Tensor>& targets, const std::string& method,
                                     const fs::path& out) {
  if (!isModelFreeMethod(method)) throw Error("not a model-free method: " + method);
  const std::string tag = hand.name + "_" + settingName(setting) + "_" + method;
  const fs::path run_dir = out / "rl_runs" / tag;
  fs::create_directories(run_dir);
  fs::create_directories(out / "rl_curves");
  fs::create_directories(out / "models");
  const double ratio = args.number("rl-ratio", 10);
  const long budget = static_cast<long>(args.number("rl-steps", ratio * static_cast<double>(data.size())));
  if (budget < 1000) throw Error("--rl-steps must be >= 1000");
  const std::uint64_t seed = static_cast<std::uint64_t>(args.number("rl-seed", 0));
  const int eval_episodes = static_cast<int>(args.number("rl-eval-episodes", 20));
  const auto norm = rl::ObservationNormaliser::fromData(data);
  rl::ReachTaskConfig task_cfg;
  task_cfg.max_steps = setting == Setting::kQuasiStatic ? 1 : static_cast<int>(args.number("max-steps-seq", 30));
  rl::ReachTask task(sim, setting, rl::targetPool(data), norm, task_cfg);
  rl::ReachTask eval_task(sim, setting, {}, norm, task_cfg);
  const std::vector<torch::Tensor> curve_targets(targets.begin(),
                                                 targets.begin() + std::min<size_t>(targets.size(), eval_episodes));
  const rl::SacConfig sac = sacConfigFrom(args);

  rl::SacRunConfig run;
  run.eval_every = static_cast<long>(args.number("rl-eval-every", std::max(1000L, budget / 20)));
  run.seed = seed;
  rl::SynergyMap synergies;
  long extra_steps = 0;  // play phase and its recording (SAR)
  std::vector<rl::CurvePoint> play_curve;
  const auto logTo = [&](const std::string& phase) {
    return [&, phase](const std::string& s) { log(tag + (phase.empty() ? "" : " " + phase), s); };
  };

  if (method == "sar") {
    const double play_fraction = args.number("sar-play", 0.25);
    if (!(play_fraction > 0 && play_fraction < 1)) throw Error("--sar-play must be in (0, 1)");
    const fs::path syn_file = run_dir / "synergies.json";
    rl::SacAgent play(task.observationDim(), task.actionDim(), sac, seed);
    rl::SacRunConfig play_run = run;
    play_run.total_steps = static_cast<long>(play_fraction * budget);
    play_run.run_dir = (run_dir / "play").string();
    const auto play_result = rl::runSac(
        task, play, play_run,
        [&](rl::SacAgent& a, rl::CurvePoint* p) {
          const auto s = rl::evaluateReachPolicy(
              eval_task, [&](const std::vector<float>& o) { return a.act(o, true); }, curve_targets,
              static_cast<int>(curve_targets.size()), 0);
          p->success_rate = s.success_rate;
          p->error_cm = s.reach_error_cm;
        },
        logTo("play"));
    play_curve = play_result.curve;
    if (fs::exists(syn_file)) {
      std::ifstream in(syn_file);
      const nlohmann::json j = nlohmann::json::parse(in);
      synergies = rl::SynergyMap::fromJson(j.at("map"), syn_file.string());
      extra_steps = j.at("steps");
    } else {
      long steps = play.steps();
      const Eigen::MatrixXf acts = recordActions(task, play, static_cast<int>(args.number("sar-episodes", 200)),
                                                 seed * 1000003ULL + 777000000ULL, &steps);
      rl::SynergyConfig sc;
      sc.count = static_cast<int>(args.number("sar-synergies", 0));
      sc.variance = args.number("sar-variance", 0.8);
      sc.phi = args.number("sar-phi", 0.66);
      sc.seed = seed;
      synergies = rl::extractSynergies(acts, sc);
      extra_steps = steps;
      std::ofstream o(syn_file);
      o << nlohmann::json{{"map", synergies.toJson()}, {"steps", steps}, {"recorded_actions", acts.rows()}}.dump(1);
    }
    log(tag, std::to_string(synergies.count) + " synergies explain " +
                 std::to_string(synergies.explained_variance.back()) + " of the play policy's action variance; " +
                 std::to_string(extra_steps) + " steps before SAR");
  }

  std::unique_ptr<rl::SynergyTask> syn_task;
  rl::RlEnv* env = &task;
  if (synergies.count) {
    syn_task = std::make_unique<rl::SynergyTask>(task, synergies);
    env = syn_task.get();
  }
  rl::SacAgent agent(env->observationDim(), env->actionDim(), sac, seed + 1000 * (method == "sar"));
  const auto handPolicy = [&](rl::SacAgent& a) {
    return [&a, &synergies, &hand](const std::vector<float>& o) {
      return synergies.handAction(a.act(o, true), hand.action_dim);
    };
  };
  run.total_steps = budget - extra_steps;
  run.run_dir = (run_dir / "main").string();
  const auto t0 = std::chrono::steady_clock::now();
  const auto result = rl::runSac(
      *env, agent, run,
      [&](rl::SacAgent& a, rl::CurvePoint* p) {
        const auto s = rl::evaluateReachPolicy(eval_task, handPolicy(a), curve_targets,
                                               static_cast<int>(curve_targets.size()), 0);
        p->success_rate = s.success_rate;
        p->error_cm = s.reach_error_cm;
      },
      logTo(""));
  if (!result.finished) throw Error(tag + " stopped before its budget");
  {
    std::ofstream c(out / "rl_curves" / (tag + ".csv"));
    c << "phase," << rl::curveCsvHeader() << "\n";
    appendCurve(c, "play", 0, play_curve);
    appendCurve(c, method == "sar" ? "sar" : "sac", extra_steps, result.curve);
  }
  ModelFreeCellResult r;
  r.summary = rl::evaluateReachPolicy(eval_task, handPolicy(agent), targets, static_cast<int>(targets.size()), 0);
  r.train_transitions = agent.steps() + extra_steps;

  rl::PolicyInfo info;
  info.method = method;
  info.hand = hand.name;
  info.setting = setting;
  info.state_dim = hand.state_dim;
  info.action_dim = hand.action_dim;
  info.obs_mean = norm.mean;
  info.obs_std = norm.std;
  info.sac = sac;
  info.synergies = synergies;
  info.task = {{"reward", "-100 x mean fingertip distance (m)"},
               {"max_steps", task_cfg.max_steps},
               {"success", "mean fingertip distance < " + std::to_string(hand.success_threshold_m) + " m, terminal"},
               {"start", "plan::startEpisode (the reach study's)"}};
  info.training = {{"transitions", r.train_transitions},
                   {"episodes", result.curve.empty() ? 0 : result.curve.back().episodes},
                   {"seconds", result.curve.empty() ? 0.0 : result.curve.back().seconds},
                   {"success_rate", r.summary.success_rate},
                   {"reach_error_cm", r.summary.reach_error_cm},
                   {"evaluation_episodes", r.summary.episodes}};
  info.provenance = {{"targets", "next states of the cell's exploration data (" + std::to_string(data.size()) + ")"},
                     {"seed", seed},
                     {"data_ratio", ratio}};
  rl::savePolicy((out / "models" / (tag + ".modex")).string(), info, agent.actor());
  log(tag, "trained on " + std::to_string(r.train_transitions) + " transitions in " +
               std::to_string(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()) + " s");
  return r;
}

}  // namespace modex::cli

// `modex bench sac`: SAC's gradient steps per second for a hand's reach networks
// (observation 2 x state, the hand's actions, [256, 256]) on a buffer of random
// transitions, the acting latency, and the simulator's control step, the three
// costs of one environment step of training.
namespace modex::cli {

int benchSac(const Args& args) {
  const HandDescription hand = loadHand(args.get("hand", "myohand"));
  const Setting setting = parseSetting(args.get("setting", "sequential"));
  const int threads = plan::checkedThreads(args.number("threads", 1), "--threads");
  plan::pinMathThreads(threads);
  const int updates = static_cast<int>(args.number("updates", 300));
  const int repeats = static_cast<int>(args.number("repeats", 5));
  if (updates < 1 || repeats < 1) throw Error("--updates and --repeats must be >= 1");
  const int obs_dim = 2 * hand.state_dim, act_dim = hand.action_dim;
  rl::SacConfig cfg;
  cfg.learning_starts = 1L << 40;  // filling the buffer updates nothing; update() is timed alone
  rl::SacAgent agent(obs_dim, act_dim, cfg, 1);
  std::mt19937_64 rng(2);
  std::normal_distribution<float> g(0, 1);
  std::vector<float> o(obs_dim), o2(obs_dim);
  for (int i = 0; i < 10000; ++i) {
    for (auto& v : o) v = g(rng);
    for (auto& v : o2) v = g(rng);
    agent.observe(o, agent.randomAction(), g(rng), o2, false);
  }
  for (int i = 0; i < 20; ++i) agent.update();  // warm-up: Adam's state, allocations
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  std::vector<double> update_ms, act_ms;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < updates; ++i) agent.update();
    update_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
                        updates);
    const auto t1 = std::chrono::steady_clock::now();
    for (int i = 0; i < updates; ++i) agent.act(o, false);
    act_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count() /
                     updates);
  }
  SimHand sim(hand);
  sim.reset(0);
  std::vector<double> sim_ms;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < updates; ++i) {
      sim.setAction(sim.randomAction());
      sim.controlStep(setting);
    }
    sim_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
                     updates);
  }
  const double u = median(update_ms), a = median(act_ms), s = median(sim_ms);
  std::printf(
      "bench sac hand=%s setting=%s obs=%d actions=%d hidden=256,256 batch=%d %s: update %.2f ms (%.0f gradient "
      "steps/s), act %.3f ms, sim step %.3f ms -> %.0f training steps/s (median of %d x %d)\n",
      hand.name.c_str(), settingName(setting).c_str(), obs_dim, act_dim, cfg.batch_size,
      plan::mathThreadsDescription().c_str(), u, 1000 / u, a, s, 1000 / (u + a + s), repeats, updates);
  return 0;
}

}  // namespace modex::cli
