// `modex bench plan` and `modex reach` (explore -> train -> reach, the README's main job).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "cli_args.h"
#include "python_reference.h"
#include "modex/core/explore.h"
#include "modex/gesture/gesture_planner.h"
#include "modex/learn/trainer.h"
#include "modex/plan/parallel.h"
#include "modex/plan/reach_eval.h"

namespace modex::cli {

learn::TrainConfig trainConfigFrom(const Args& args, Setting setting);

int benchInHandPlan(const Args& args, double sgemm_gflops);

double medianOf(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

namespace {

// A model with the right shape and plausible normaliser; random weights time the same as trained ones.
std::shared_ptr<learn::InternalModel> randomModel(const HandDescription& hand, Setting setting, learn::ModelKind kind,
                                                  const std::vector<int>& hidden) {
  learn::ModelInfo info;
  info.kind = kind;
  info.hand = hand.name;
  info.setting = setting;
  info.state_dim = hand.state_dim;
  info.action_dim = hand.action_dim;
  info.hidden = hidden;
  info.state_mean.assign(hand.state_dim, 0.05f);
  info.state_std.assign(hand.state_dim, 0.02f);
  if (kind == learn::ModelKind::kInverse) info.sigma.assign(hand.action_dim, 0.3f);
  torch::manual_seed(1);
  learn::Mlp net(info.inputs(), hidden, info.outputs());
  return std::make_shared<learn::InternalModel>(info, net);
}

// What a straightforward libtorch (or PyTorch) step does: autograd on, a concatenation and
// normalisation per step, fresh tensors every call. The comparison for bench plan.
class NaiveDynamics : public plan::Dynamics {
 public:
  explicit NaiveDynamics(std::shared_ptr<learn::InternalModel> m) : m_(std::move(m)) {}
  int stateDim() const override { return m_->info().state_dim; }
  int actionDim() const override { return m_->info().action_dim; }
  void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* traj) override {
    torch::Tensor s = start.reshape({1, -1}).expand({actions.size(0), stateDim()});
    std::vector<torch::Tensor> out;
    for (int64_t t = 0; t < actions.size(1); ++t) {
      s = m_->predictNext(s, actions.select(1, t));
      out.push_back(s);
    }
    *traj = torch::stack(out, 1).detach();
  }

 private:
  std::shared_ptr<learn::InternalModel> m_;
};


}  // namespace

double sgemmGflops() {
  const torch::Tensor a = torch::randn({600, 256}), b = torch::randn({256, 256});
  torch::Tensor c = torch::empty({600, 256});
  std::vector<double> rates;
  for (int rep = 0; rep < 7; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < 200; ++i) torch::mm_out(c, a, b);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rates.push_back(200 * 2.0 * 600 * 256 * 256 / s / 1e9);
  }
  return medianOf(rates);
}

// The machine's sgemm rate for a rows x k x n product cut into `streams` row blocks,
// each multiplied on its own thread at once (as the planner's threads run): GFLOP/s in all.
double sgemmRate(int64_t rows, int64_t k, int64_t n, int streams) {
  std::vector<torch::Tensor> a, c;
  const torch::Tensor b = torch::randn({k, n});
  for (int t = 0; t < streams; ++t) {
    a.push_back(torch::randn({rows / streams, k}));
    c.push_back(torch::empty({rows / streams, n}));
  }
  std::vector<double> rates;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> pool;
    for (int t = 0; t < streams; ++t) {
      pool.emplace_back([&, t] {
        for (int i = 0; i < 40; ++i) torch::mm_out(c[t], a[t], b);
      });
    }
    for (auto& t : pool) t.join();
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rates.push_back(40.0 * 2.0 * static_cast<double>(rows / streams * streams) * k * n / sec / 1e9);
  }
  return medianOf(rates);
}

int benchPlan(const Args& args) {
  // the planner's threads each run one GEMM stream; --blas-threads gives OpenBLAS (and torch)
  // more threads instead, to compare the two ways of using the cores
  const int threads = plan::checkedThreads(args.number("threads", 1), "--threads");
  const int blas_threads = plan::checkedThreads(args.number("blas-threads", 1), "--blas-threads");
  plan::pinMathThreads(blas_threads);
  std::printf("bench sgemm gflops=%.1f shape=600x256x256 streams=1 %s\n", sgemmGflops(),
              plan::mathThreadsDescription().c_str());
  if (const std::string w = plan::blasKernelWarning(); !w.empty()) std::fprintf(stderr, "bench warning: %s\n", w.c_str());
  if (args.options.count("task")) return benchInHandPlan(args, 0);
  std::vector<std::string> hands = splitList(args.get("hand", "myohand"));
  if (hands.size() == 1 && hands[0] == "all") hands = {"robotiq", "allegro", "shadow", "myohand", "xhand"};
  std::vector<std::string> settings = splitList(args.get("setting", "sequential"));
  if (settings.size() == 1 && settings[0] == "all") settings = {"quasi_static", "sequential"};
  std::vector<std::string> methods = splitList(args.get("method", "modex"));
  if (methods.size() == 1 && methods[0] == "all") methods = plan::methodNames();
  const int repeats = static_cast<int>(args.number("repeats", 15));
  if (repeats < 1) throw Error("--repeats must be >= 1");
  const bool naive = args.flag("naive", true);
  for (const auto& hand_name : hands) {
    const HandDescription hand = loadHand(hand_name);
    for (const auto& setting_name : settings) {
      const Setting setting = parseSetting(setting_name);
      const auto hidden = learn::defaultTrainConfig(learn::ModelKind::kForward, setting).hidden;
      plan::ModelSet models;
      models.forward = randomModel(hand, setting, learn::ModelKind::kForward, hidden);
      models.inverse = randomModel(hand, setting, learn::ModelKind::kInverse, {256, 256, 256, 256});
      models.simulator = SimModel::load(hand);
      SimHand sim(models.simulator);
      for (const auto& method_name : methods) {
        const plan::Method method = plan::parseMethod(method_name);
        plan::PlannerConfig cfg = plan::PlannerConfig::defaults(setting, hand.name);
        cfg.epsilon = 0;  // time the full budget
        cfg.threads = threads;
        plan::ReachPlanner planner(hand, setting, method, cfg, models);
        const plan::LearnedDynamics flops_model(models.forward);
        std::vector<double> ms;
        long samples = 0;
        for (int r = 0; r < repeats + 2; ++r) {
          const torch::Tensor s = torch::rand({hand.state_dim}) * 0.04f + 0.03f;
          const torch::Tensor t = torch::rand({hand.state_dim}) * 0.04f + 0.03f;
          const plan::PlanResult p = planner.plan(s, t, &sim);
          if (r >= 2) ms.push_back(p.compute_ms);  // two warm-up plans
          samples = p.samples_used;
        }
        const double step_ms = medianOf(ms);
        double flops = flops_model.flopsPerStep() * static_cast<double>(samples) * cfg.horizon;
        if (method == plan::Method::kFmBgd) flops *= 3;  // forward and backward passes
        if (method == plan::Method::kSimCem) flops = 0;  // no network
        const double gflops = flops / step_ms / 1e6;
        // the same run, right after: the widest layer at this batch, as the planner's threads split it
        const double sgemm = sgemmRate(cfg.samples, hidden.front(), hidden.front(), threads);
        std::printf("bench plan hand=%s setting=%s method=%s threads=%d blas_threads=%d ms_per_step=%.2f "
                    "gflop_per_step=%.2f gflops=%.1f sgemm_gflops=%.1f sgemm_fraction=%.0f%% samples=%ld horizon=%d",
                    hand.name.c_str(), setting_name.c_str(), method_name.c_str(), threads, blas_threads, step_ms,
                    flops / 1e9, gflops, sgemm, 100 * gflops / sgemm, samples, cfg.horizon);
        const bool cem = method == plan::Method::kModex || method == plan::Method::kFmCem;
        if (naive && cem) {
          NaiveDynamics slow(models.forward);
          plan::CemOptimizer slow_cem(cfg);
          std::vector<double> slow_ms;
          for (int r = 0; r < std::max(3, repeats / 3); ++r) {
            const torch::Tensor s = torch::rand({hand.state_dim}) * 0.04f + 0.03f;
            plan::ReachCost cost(torch::rand({hand.state_dim}) * 0.04f + 0.03f);
            slow_ms.push_back(slow_cem.plan(s, slow, cost, nullptr).compute_ms);
          }
          std::printf(" naive_ms_per_step=%.2f speedup=%.2f", medianOf(slow_ms), medianOf(slow_ms) / step_ms);
        }
        if (args.flag("compare-python", false) && cem) {
          std::string widths;
          for (int h : hidden) widths += (widths.empty() ? "" : ",") + std::to_string(h);
          const int py_threads = std::max(threads, blas_threads);
          const double py_ms = pythonReference(
              "plan",
              {{"state", std::to_string(hand.state_dim)}, {"action", std::to_string(hand.action_dim)},
               {"hidden", widths}, {"samples", std::to_string(cfg.samples)}, {"horizon", std::to_string(cfg.horizon)},
               {"iterations", std::to_string(cfg.iterations)}, {"elites", std::to_string(cfg.elites)},
               {"beta", std::to_string(cfg.beta)}, {"repeats", std::to_string(repeats)}},
              py_threads, "ms_per_step");
          std::printf(" python_threads=%d python_ms_per_step=%.2f python_over_cpp=%.2f", py_threads, py_ms,
                      py_ms / step_ms);
        }
        std::printf("\n");
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

// `modex bench sandbox`: what the cost sandbox adds, per cost call and per
// gesture MPC step (both CEMs of GesturePlanner::plan), against the same
// function in-process. Random-weight models of the hand; one core.
int benchSandbox(const Args& args) {
  torch::set_num_threads(1);
  const HandDescription hand = loadHand(args.get("hand", "allegro"));
  const gesture::GestureConventions conventions = gesture::loadConventions(hand);
  const gesture::GestureLibrary library =
      gesture::GestureLibrary::load(gesture::GestureLibrary::defaultPath(hand.name), hand.name);
  const std::string name = args.get("gesture", "ok");
  const gesture::LibraryGesture* g = library.find(name);
  if (!g) throw Error("the library of " + hand.name + " has no gesture '" + name + "'");
  const int calls = static_cast<int>(args.number("calls", 2000));
  const int steps = static_cast<int>(args.number("steps", 15));
  plan::ModelSet models;
  models.forward = randomModel(hand, Setting::kQuasiStatic, learn::ModelKind::kForward,
                               learn::defaultTrainConfig(learn::ModelKind::kForward, Setting::kQuasiStatic).hidden);
  models.inverse = randomModel(hand, Setting::kQuasiStatic, learn::ModelKind::kInverse, {256, 256, 256, 256});
  gesture::GestureConfig cfg = gesture::GestureConfig::defaults(hand.name);
  gesture::GesturePlanner planner(hand, models, cfg);
  const torch::Tensor reference = torch::rand({hand.state_dim}) * 0.04f + 0.03f;
  gesture::CostSandbox sandbox;
  sandbox.ensureReady();
  gesture::ScriptCost here(g->source, conventions, reference);
  gesture::ScriptCost there(g->source, conventions, reference, {}, &sandbox);
  const int n = cfg.planner.samples;
  const torch::Tensor batch = (reference.unsqueeze(0) + 0.03 * torch::randn({n, hand.state_dim})).unsqueeze(1);
  std::vector<double> in_us, sb_us;
  for (int r = 0; r < calls; ++r) {  // interleaved, so that drift hits both
    for (auto* c : {&here, &there}) {
      const auto t0 = std::chrono::steady_clock::now();
      c->evaluate(batch, torch::Tensor());
      const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
      (c == &here ? in_us : sb_us).push_back(us);
    }
  }
  std::vector<double> in_ms, sb_ms;
  for (int r = 0; r < steps + 2; ++r) {
    const torch::Tensor s = torch::rand({hand.state_dim}) * 0.04f + 0.03f;
    for (auto* c : {&here, &there}) {
      torch::manual_seed(r);  // the same samples for both
      const plan::PlanResult p = planner.plan(s, *c);
      if (r >= 2) (c == &here ? in_ms : sb_ms).push_back(p.compute_ms);
    }
  }
  const double call_in = medianOf(in_us), call_sb = medianOf(sb_us), step_in = medianOf(in_ms), step_sb = medianOf(sb_ms);
  const long calls_per_step = 2L * cfg.planner.iterations;  // two CEMs (the inverse model's prior refines)
  std::printf("bench sandbox hand=%s gesture=%s samples=%d call_us_in_process=%.1f call_us_sandbox=%.1f "
              "call_overhead_us=%.1f\n",
              hand.name.c_str(), name.c_str(), n, call_in, call_sb, call_sb - call_in);
  std::printf("bench sandbox hand=%s gesture=%s cost_calls_per_step=%ld step_ms_in_process=%.2f step_ms_sandbox=%.2f "
              "step_overhead_pct=%.1f\n",
              hand.name.c_str(), name.c_str(), calls_per_step, step_in, step_sb, 100.0 * (step_sb - step_in) / step_in);
  return 0;
}

// explore -> train -> reach, in-process: the README's main job.
int reach(const Args& args) {
  HandDescription hand = loadHand(args.get("hand", "allegro"));
  const Setting setting = parseSetting(args.get("setting", "quasi_static"));
  if (args.options.count("skip-frames")) {  // an experiment's knob: how long each action is held
    const int skip = static_cast<int>(args.number("skip-frames", 0));
    if (skip <= 0) throw Error("--skip-frames must be > 0, got " + args.get("skip-frames", ""));
    (setting == Setting::kQuasiStatic ? hand.skip_frames_quasi_static : hand.skip_frames_sequential) = skip;
  }
  const std::vector<std::string> methods = splitList(args.get("method", "modex,fm_cem"));
  const int transitions = static_cast<int>(args.number("transitions", 5000));
  const int threads = plan::checkedThreads(args.number("threads", plan::hardwareThreads()), "--threads");
  plan::ReachEvalConfig eval;
  eval.episodes = static_cast<int>(args.number("episodes", 20));
  eval.max_steps = static_cast<int>(args.number("max-steps", 0));
  eval.seed = static_cast<std::uint64_t>(args.number("seed", 0));
  // bad input refused before minutes of exploring and training
  if (eval.episodes <= 0) throw Error("--episodes must be > 0, got " + args.get("episodes", ""));
  if (eval.max_steps < 0) throw Error("--max-steps must be >= 0 (0: the setting's default), got " + args.get("max-steps", ""));
  if (transitions <= 0) throw Error("--transitions must be > 0, got " + args.get("transitions", ""));
  if (methods.empty()) throw Error("--method names no method");
  for (const auto& name : methods) plan::parseMethod(name);
  const auto sim = SimModel::load(hand);
  const auto t0 = std::chrono::steady_clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

  ExploreConfig e;
  e.setting = setting;
  e.transitions = transitions;
  e.seed = 1;
  const TransitionSet data = explore(sim, e);
  e.seed = 2;
  e.transitions = std::max(500, transitions / 10);
  const TransitionSet held_out = explore(sim, e);
  std::printf("[%5.1fs] explored %zu %s transitions on %s (+%zu held out for targets)\n", seconds(), data.size(),
              settingName(setting).c_str(), hand.name.c_str(), held_out.size());
  std::fflush(stdout);

  plan::ModelSet models;
  models.simulator = sim;
  auto trainKind = [&](learn::ModelKind kind) {
    Args a = args;
    a.options["kind"] = learn::modelKindName(kind);
    learn::TrainConfig cfg = trainConfigFrom(a, setting);
    if (!args.options.count("lr")) cfg.learning_rate = 1e-3;  // small data, short runs: a larger step
    if (!args.options.count("epochs")) cfg.epochs = setting == Setting::kQuasiStatic ? 150 : 40;
    const learn::TrainResult r = learn::train(data, cfg);
    std::printf("[%5.1fs] trained %s model: %d epochs, validation %s %.3g\n", seconds(),
                learn::modelKindName(kind).c_str(), r.epochs_run,
                kind == learn::ModelKind::kForward ? "one-step MSE (m^2)" : "action MAE",
                r.history.back().validation_mse_m2);
    std::fflush(stdout);
    return std::make_shared<learn::InternalModel>(r.info, r.net);
  };
  models.forward = trainKind(learn::ModelKind::kForward);
  if (std::find(methods.begin(), methods.end(), "modex") != methods.end()) {
    models.inverse = trainKind(learn::ModelKind::kInverse);
  }
  const auto targets = plan::drawTargets(held_out, eval.episodes, 3);
  plan::pinMathThreads(1);  // the planner's threads each run one GEMM stream
  // --save-poses FILE: every episode's first and last pose and its target, for scripts/render_reach.sh
  const std::string poses_path = args.get("save-poses", "");
  eval.keep_poses = !poses_path.empty();
  nlohmann::json poses = {{"hand", hand.name}, {"setting", settingName(setting)}, {"frame", hand.hand_frame},
                          {"threshold_m", hand.success_threshold_m}, {"episodes", nlohmann::json::array()}};
  for (const auto& name : methods) {
    const plan::Method method = plan::parseMethod(name);
    plan::PlannerConfig cfg = plan::PlannerConfig::defaults(setting, hand.name);
    cfg.threads = threads;
    const plan::ReachSummary s = plan::evaluateReach(hand, setting, method, cfg, models, targets, eval);
    for (size_t e = 0; e < s.per_episode.size() && eval.keep_poses; ++e) {
      const auto& ep = s.per_episode[e];
      const torch::Tensor t = targets[e].to(torch::kFloat64).contiguous();
      poses["episodes"].push_back({{"method", name}, {"episode", e}, {"success", ep.success},
                                   {"error_cm", 100 * ep.error_m}, {"steps", ep.steps},
                                   {"start_qpos", ep.start_qpos}, {"final_qpos", ep.final_qpos},
                                   {"target", std::vector<double>(t.data_ptr<double>(), t.data_ptr<double>() + t.numel())}});
    }
    std::printf("reach hand=%s setting=%s method=%s episodes=%d success_rate=%.0f%% reach_error_cm=%.2f "
                "authors_error_cm=%.2f planning_samples=%ld ms_per_step=%.1f train_transitions=%zu\n",
                hand.name.c_str(), settingName(setting).c_str(), name.c_str(), s.episodes, s.success_rate,
                s.reach_error_cm, s.authors_error_cm, s.planning_samples, s.ms_per_step, data.size());
    std::fflush(stdout);
  }
  if (eval.keep_poses) {
    std::ofstream(poses_path) << poses.dump(1) << "\n";
    std::printf("wrote the episodes' poses to %s\n", poses_path.c_str());
  }
  std::printf("[%5.1fs] done. reach_error_cm: mean over fingertips of the fingertip-target distance; "
              "success: below %.2f cm\n", seconds(), 100 * hand.success_threshold_m);
  return 0;
}

}  // namespace modex::cli
