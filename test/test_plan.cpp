// The planners: CEM converges on a known quadratic, an exact inverse model
// makes bidirectional planning converge in one iteration, RS and BGD lower
// the cost, and MPC with a small trained model reaches targets in sim.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <cstdio>
#include <initializer_list>
#include <filesystem>
#include <fstream>

#include "modex/core/error.h"
#include "modex/core/hand_description.h"
#include "modex/core/explore.h"
#include "modex/learn/trainer.h"
#include "modex/plan/reach_eval.h"
#include "small_models.h"

using namespace modex;
using namespace modex::plan;

namespace {

// s' = s + 0.1 * a: linear, smooth, differentiable (2 states, 2 actions).
class LinearDynamics : public Dynamics {
 public:
  int stateDim() const override { return 2; }
  int actionDim() const override { return 2; }
  void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* traj) override {
    *traj = (start.reshape({1, 1, 2}) + 0.1 * actions.cumsum(1)).detach();
  }
  torch::Tensor rolloutDifferentiable(const torch::Tensor& start, const torch::Tensor& actions) override {
    return start.reshape({1, 1, 2}) + 0.1 * actions.cumsum(1);
  }
};

// cost = || a - a* ||^2 summed over the horizon: a known quadratic
class QuadraticCost : public Cost {
 public:
  explicit QuadraticCost(torch::Tensor best) : best_(std::move(best)) {}
  torch::Tensor evaluate(const torch::Tensor&, const torch::Tensor& actions) override {
    return (actions - best_.unsqueeze(0)).pow(2).sum({1, 2});
  }

 private:
  torch::Tensor best_;
};

// The quadratic, except where the first action's first coordinate is above `above`: NaN
// there (a model or cost function that diverges in part of the action space).
class PartlyNanCost : public QuadraticCost {
 public:
  PartlyNanCost(torch::Tensor best, double above) : QuadraticCost(std::move(best)), above_(above) {}
  torch::Tensor evaluate(const torch::Tensor& traj, const torch::Tensor& actions) override {
    const torch::Tensor c = QuadraticCost::evaluate(traj, actions);
    return torch::where(actions.select(1, 0).select(1, 0) > above_, torch::full_like(c, NAN), c);
  }

 private:
  double above_;
};

PlannerConfig smallConfig() {
  PlannerConfig c = PlannerConfig::defaults(Setting::kSequential);
  c.horizon = 2;
  c.samples = 300;
  c.elites = 20;
  c.iterations = 12;
  c.epsilon = 0;
  return c;
}

}  // namespace

TEST(Optimisers, NeverChooseANonFiniteCostAndSayWhenEverySampleHasOne) {
  const torch::Tensor best = torch::tensor({{-0.3f, -0.6f}, {-0.2f, 0.5f}});
  LinearDynamics dyn;
  PartlyNanCost half(best, 0.0);  // NaN wherever a[0][0] > 0: the optimum is outside
  CemOptimizer cem(smallConfig());
  const PlanResult r = cem.plan(torch::zeros({2}), dyn, half, nullptr);
  EXPECT_TRUE(std::isfinite(r.cost));
  EXPECT_LE(r.actions[0][0].item<double>(), 0.0);
  EXPECT_LT((r.actions - best).abs().max().item<double>(), 0.05);
  PlannerConfig rs_cfg = smallConfig();
  rs_cfg.rs_samples = 2000;
  RandomShooting rs(rs_cfg);
  const PlanResult r2 = rs.plan(torch::zeros({2}), dyn, half, nullptr);
  EXPECT_TRUE(std::isfinite(r2.cost));
  EXPECT_LE(r2.actions[0][0].item<double>(), 0.0);
  PartlyNanCost all(best, -2.0);  // NaN everywhere
  for (Optimizer* o : std::initializer_list<Optimizer*>{&cem, &rs}) {
    try {
      o->plan(torch::zeros({2}), dyn, all, nullptr);
      ADD_FAILURE() << "a plan with only non-finite costs was returned";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("non-finite predicted cost"), std::string::npos) << e.what();
    }
  }
}

TEST(Cem, ConvergesOnAKnownQuadratic) {
  const torch::Tensor best = torch::tensor({{0.3f, -0.6f}, {-0.2f, 0.5f}});
  QuadraticCost cost(best);
  LinearDynamics dyn;
  CemOptimizer cem(smallConfig());
  const PlanResult r = cem.plan(torch::zeros({2}), dyn, cost, nullptr);
  EXPECT_LT((r.actions - best).abs().max().item<double>(), 0.03);
  EXPECT_LT(r.cost, 1e-3);
  EXPECT_EQ(r.samples_used, 300 * 12);
  EXPECT_EQ(r.iterations, 12);
}

TEST(Cem, StopsEarlyWhenTheVarianceCollapses) {
  QuadraticCost cost(torch::zeros({2, 2}));
  LinearDynamics dyn;
  PlannerConfig c = smallConfig();
  c.epsilon = 1e-2;
  CemOptimizer cem(c);
  const PlanResult r = cem.plan(torch::zeros({2}), dyn, cost, nullptr);
  EXPECT_LT(r.iterations, 12);
  EXPECT_LT((r.actions).abs().max().item<double>(), 0.1);
}

TEST(Cem, WithAnExactInversePriorBidirectionalPlanningConvergesInOneIteration) {
  const torch::Tensor best = torch::tensor({{0.3f, -0.6f}, {0.3f, -0.6f}});
  QuadraticCost cost(best);
  LinearDynamics dyn;
  PlannerConfig c = smallConfig();
  c.iterations = 1;
  // the exact inverse model: mean at the optimum, the small variance its sigma would give
  Prior prior{best.clone(), torch::full({2, 2}, 1e-4)};
  CemOptimizer with_prior(c);
  const PlanResult r = with_prior.plan(torch::zeros({2}), dyn, cost, &prior);
  EXPECT_LT(r.cost, 1e-3);
  CemOptimizer without(c);
  const double blind = without.plan(torch::zeros({2}), dyn, cost, nullptr).cost;
  EXPECT_GT(blind, 20 * r.cost) << "one iteration from N(0, 1) should not get there; with the prior: " << r.cost;
}

TEST(Cem, SamplesStayInsideTheActionBounds) {
  class Spy : public Cost {
   public:
    torch::Tensor evaluate(const torch::Tensor&, const torch::Tensor& a) override {
      max_abs = std::max(max_abs, a.abs().max().item<double>());
      return a.sum({1, 2});
    }
    double max_abs = 0;
  } spy;
  LinearDynamics dyn;
  PlannerConfig c = smallConfig();
  c.initial_variance = 25.0;
  CemOptimizer cem(c);
  const PlanResult r = cem.plan(torch::zeros({2}), dyn, spy, nullptr);
  EXPECT_LE(spy.max_abs, 1.0);
  EXPECT_LT(r.actions.max().item<double>(), -0.9) << "the optimum is the lower bound";
}

TEST(RandomShootingAndBgd, LowerTheCostOnASmoothProblem) {
  LinearDynamics dyn;
  ReachCost cost(torch::tensor({0.1f, -0.15f}));
  const torch::Tensor start = torch::zeros({2});
  const torch::Tensor zero_actions = torch::zeros({1, 2, 2});
  torch::Tensor traj;
  dyn.rollout(start, zero_actions, &traj);
  const double idle = cost.evaluate(traj, zero_actions).item<double>();
  PlannerConfig c = smallConfig();
  c.rs_samples = 2000;
  c.bgd_steps = 60;
  c.bgd_batch = 8;
  c.bgd_learning_rate = 0.1;
  const PlanResult rs = RandomShooting(c).plan(start, dyn, cost, nullptr);
  const PlanResult bgd = BatchGradientDescent(c).plan(start, dyn, cost, nullptr);
  EXPECT_LT(rs.cost, 0.5 * idle);
  EXPECT_LT(bgd.cost, 0.5 * idle);
  EXPECT_EQ(rs.samples_used, 2000);
  EXPECT_EQ(bgd.samples_used, 8 * 60);
  EXPECT_LE(bgd.actions.abs().max().item<double>(), 1.0);
}

TEST(Planner, MethodsConfigurationAndTargetsAreChecked) {
  EXPECT_EQ(parseMethod("fm_bgd"), Method::kFmBgd);
  EXPECT_THROW(parseMethod("cem"), Error);
  PlannerConfig c = PlannerConfig::defaults(Setting::kQuasiStatic, "myohand");
  EXPECT_EQ(c.horizon, 1);
  EXPECT_EQ(c.samples, 400);
  EXPECT_EQ(c.iterations, 5);
  EXPECT_DOUBLE_EQ(c.beta, 0.1);
  EXPECT_DOUBLE_EQ(c.prior_variance_fallback, 0.45);
  c.elites = 0;
  EXPECT_THROW(c.validate(Method::kModex), Error);
  const HandDescription hand = loadHand("allegro");
  try {
    checkedTarget(std::vector<double>(11, 0.0), hand);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("needs 12"), std::string::npos) << e.what();
  }
  std::vector<double> nan(12, 0.0);
  nan[5] = std::nan("");
  EXPECT_THROW(checkedTarget(nan, hand), Error);
  ModelSet none;
  EXPECT_THROW(ReachPlanner(hand, Setting::kQuasiStatic, Method::kFmCem, PlannerConfig::defaults(Setting::kQuasiStatic), none), Error);
  none.simulator = SimModel::load(hand);
  EXPECT_NO_THROW(ReachPlanner(hand, Setting::kQuasiStatic, Method::kSimCem, PlannerConfig::defaults(Setting::kQuasiStatic), none));
}

// The planner on every core: the sample batch split across threads gives the same
// trajectories as one thread and as the network's own forward pass.
TEST(LearnedDynamics, FastRolloutMatchesTheNetworkForEveryThreadCount) {
  const HandDescription hand = loadHand("myohand");
  learn::ModelInfo info;  // the MyoHand sequential model's shape, random weights
  info.kind = learn::ModelKind::kForward;
  info.hand = hand.name;
  info.setting = Setting::kSequential;
  info.state_dim = hand.state_dim;
  info.action_dim = hand.action_dim;
  info.hidden = {256, 256, 256, 256};
  for (int i = 0; i < hand.state_dim; ++i) {
    info.state_mean.push_back(0.03f + 0.002f * i);
    info.state_std.push_back(0.01f + 0.001f * i);
  }
  torch::manual_seed(3);
  auto model = std::make_shared<learn::InternalModel>(info, learn::Mlp(info.inputs(), info.hidden, info.outputs()));
  const torch::Tensor start = torch::rand({hand.state_dim}) * 0.04f + 0.03f;
  const torch::Tensor actions = torch::rand({37, 4, hand.action_dim}) * 2 - 1;
  torch::Tensor want;
  {
    torch::NoGradGuard no_grad;
    torch::Tensor s = start.reshape({1, -1}).expand({37, hand.state_dim}).contiguous();
    std::vector<torch::Tensor> ref;
    for (int t = 0; t < 4; ++t) {
      s = model->predictNext(s, actions.select(1, t));
      ref.push_back(s);
    }
    want = torch::stack(ref, 1);
  }
  torch::Tensor one;
  LearnedDynamics(model, 1).rollout(start, actions, &one);
  ASSERT_TRUE(torch::allclose(one, want, 1e-4, 1e-6)) << "max diff " << (one - want).abs().max().item<double>();
  for (int threads : {1, 2, 3}) {
    {
      LearnedDynamics dyn(model, threads);
      EXPECT_EQ(dyn.threads(), threads);
      // a full batch, then smaller ones (fewer rows than threads too) on the same buffers
      for (int64_t n : {37, 5, 2, 1, 37}) {
        torch::Tensor traj;
        dyn.rollout(start, actions.slice(0, 0, n), &traj);
        ASSERT_EQ(traj.sizes(), want.slice(0, 0, n).sizes());
        EXPECT_TRUE(torch::allclose(traj, one.slice(0, 0, n), 1e-4, 1e-6))
            << threads << " threads, " << n << " rows: max diff from one thread "
            << (traj - one.slice(0, 0, n)).abs().max().item<double>();
        EXPECT_TRUE(torch::allclose(traj, want.slice(0, 0, n), 1e-4, 1e-6))
            << threads << " threads, " << n << " rows: max diff from the network "
            << (traj - want.slice(0, 0, n)).abs().max().item<double>();
      }
    }
  }
  torch::Tensor traj;
  EXPECT_THROW(LearnedDynamics(model, 2).rollout(start, torch::zeros({4, 2, 3}), &traj), Error);
  EXPECT_THROW(LearnedDynamics(model, 0), Error);
}

TEST(LearnedDynamics, ThreadCountsAreCheckedAndEveryPartRunsOnce) {
  PlannerConfig c = PlannerConfig::defaults(Setting::kSequential);
  EXPECT_EQ(c.threads, 1);
  c.threads = 2;
  EXPECT_NO_THROW(c.validate(Method::kModex));
  for (int bad : {0, -1, maxPlannerThreads() + 1}) {
    c.threads = bad;
    try {
      c.validate(Method::kFmCem);
      FAIL() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("threads must be in [1, " + std::to_string(maxPlannerThreads())),
                std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(checkedThreads(3, "--threads"), 3);
  for (double bad : {0.0, 2.5, 1e9, static_cast<double>(NAN)}) {
    try {
      checkedThreads(bad, "--threads");
      FAIL() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("--threads must be"), std::string::npos) << e.what();
    }
  }
  PartPool pool(3);
  for (int64_t n : {1, 2, 3, 7, 100}) {
    std::vector<int> seen(n, 0);
    pool.run(n, [&](int, int64_t lo, int64_t hi) {
      for (int64_t i = lo; i < hi; ++i) ++seen[i];
    });
    EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), n) << n;
  }
  // an exception in a worker's part reaches the caller, and the pool goes on working
  EXPECT_THROW(pool.run(9, [](int part, int64_t, int64_t) {
    if (part == 2) throw Error("part 2 failed");
  }), Error);
  int calls = 0;
  std::mutex m;
  pool.run(9, [&](int, int64_t, int64_t) {
    std::lock_guard<std::mutex> lock(m);
    ++calls;
  });
  EXPECT_EQ(calls, 3);
}

TEST(Metrics, ReachErrorsOnHandMadeCases) {
  // two fingertips: one on target, one 3-4-0 = 5 cm away
  const torch::Tensor target = torch::zeros({6});
  const torch::Tensor state = torch::tensor({0.f, 0.f, 0.f, 0.03f, 0.04f, 0.f});
  EXPECT_NEAR(meanFingertipDistance(state, target), 0.025, 1e-7);
  EXPECT_NEAR(authorsReachError(state, target), 0.01, 1e-7);
  ReachCost cost(target, 0.5);
  const torch::Tensor traj = torch::stack({state, state}).unsqueeze(0);  // [1, 2, 6]
  EXPECT_NEAR(cost.evaluate(traj, torch::zeros({1, 2, 1})).item<double>(), 0.05 * 1.5, 1e-6);
}

// End to end on a real hand model: small data, small networks, MPC in sim.
TEST(ReachInSim, ModexWithASmallTrainedModelReachesTargets) {
  const auto small = modex::testing::trainSmallAllegroModels();
  const HandDescription& hand = small.hand;
  const ModelSet& models = small.models;
  const auto& targets = small.targets;
  const auto sim = models.simulator;
  ReachEvalConfig eval;
  eval.episodes = 10;
  const PlannerConfig cfg = PlannerConfig::defaults(Setting::kQuasiStatic, "allegro");
  const ReachSummary s = evaluateReach(hand, Setting::kQuasiStatic, Method::kModex, cfg, models, targets, eval);
  std::printf("[ reach    ] allegro modex success %.0f %% (>= 70), error %.3f cm (< 1.5)\n", s.success_rate,
              s.reach_error_cm);
  EXPECT_GE(s.success_rate, 70.0);
  EXPECT_LT(s.reach_error_cm, 1.5);
  EXPECT_EQ(s.planning_samples, 2000);
  // doing nothing is far worse: the targets are not the start pose
  double idle = 0;
  SimHand hand_sim(sim);
  for (int i = 0; i < 10; ++i) {
    startEpisode(hand_sim, Setting::kQuasiStatic, i);
    SimEnvironment env(&hand_sim, Setting::kQuasiStatic);
    idle += meanFingertipDistance(env.observe(), targets[i]);
  }
  EXPECT_GT(100 * idle / 10, 2 * s.reach_error_cm);

  // the stricter thresholds: the same episodes, the threshold's own figures unchanged, each rate
  // what the episodes' final errors say
  eval.stricter = {0.75, 0.5};
  const ReachSummary strict = evaluateReach(hand, Setting::kQuasiStatic, Method::kModex, cfg, models, targets, eval);
  EXPECT_DOUBLE_EQ(strict.success_rate, s.success_rate);
  EXPECT_DOUBLE_EQ(strict.reach_error_cm, s.reach_error_cm);
  ASSERT_EQ(strict.success_rate_stricter.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    int below = 0;
    for (const auto& ep : strict.per_episode) below += ep.error_m < eval.stricter[i] * hand.success_threshold_m;
    EXPECT_DOUBLE_EQ(strict.success_rate_stricter[i], 100.0 * below / eval.episodes) << eval.stricter[i];
  }
  EXPECT_LE(strict.success_rate_stricter[1], strict.success_rate_stricter[0]);
  EXPECT_LE(strict.success_rate_stricter[0], strict.success_rate);
  eval.stricter = {1.5};
  EXPECT_THROW(evaluateReach(hand, Setting::kQuasiStatic, Method::kModex, cfg, models, targets, eval), Error);
}

// `modex eval reach` end to end on a tiny study: the outputs, resuming, bad input.
namespace {
std::string run(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  char buf[4096];
  while (fgets(buf, sizeof(buf), p)) out += buf;
  *status = pclose(p);
  return out;
}
}  // namespace

TEST(EvalReach, ATinyStudyWritesTheTableAndResumesWithoutRedoingCells) {
  const std::string dir = "/tmp/modex_eval_" + std::to_string(::getpid());
  const std::string cmd = std::string(MODEX_CLI) + " eval reach --out " + dir +
                          " --hands robotiq --settings quasi_static --methods fm_cem,modex --episodes 3"
                          " --transitions-qs 600 --epochs-qs 3 --hidden 32,32";
  int status = 0;
  const std::string first = run(cmd, &status);
  ASSERT_EQ(status, 0) << first;
  std::ifstream csv(dir + "/reach.csv");
  std::string header, row1, row2;
  std::getline(csv, header);
  std::getline(csv, row1);
  std::getline(csv, row2);
  EXPECT_EQ(header.rfind("hand,setting,method,success_rate,reach_error_cm,planning_samples,ms_per_step,train_transitions", 0), 0u);
  EXPECT_EQ(row1.rfind("robotiq,quasi_static,fm_cem,", 0), 0u) << row1;
  EXPECT_EQ(row2.rfind("robotiq,quasi_static,modex,", 0), 0u) << row2;
  EXPECT_NE(row2.find(",2000,"), std::string::npos) << "P.S. = 400 samples x 5 iterations: " << row2;
  std::ifstream md(dir + "/reach.md");
  const std::string table((std::istreambuf_iterator<char>(md)), {});
  EXPECT_NE(table.find("| MoDex |"), std::string::npos);
  EXPECT_NE(table.find("(91 / 0.72 / 0.8k)"), std::string::npos) << "the paper's figure beside ours";
  EXPECT_NE(header.find("success_rate_0.75x,success_rate_0.5x"), std::string::npos) << header;
  EXPECT_NE(table.find("at 0.75x / 0.5x the hand's threshold"), std::string::npos) << table;
  EXPECT_NE(table.find("Models trained on (random-exploration transitions): robotiq 600;"), std::string::npos)
      << table;
  EXPECT_NE(first.find("data: 600 transitions, 3 epochs (the command line's)"), std::string::npos) << first;
  const std::string second = run(cmd, &status);
  EXPECT_EQ(status, 0);
  EXPECT_NE(second.find("all cells done"), std::string::npos) << second;
  EXPECT_EQ(second.find("episode"), std::string::npos) << "a resumed study must not redo finished cells";

  // --check reruns the cells' episodes with the stored models: the same episodes give the same
  // rates, so every stored rate is inside its interval ...
  const std::string check = std::string(MODEX_CLI) + " eval reach --check " + dir + " --check-episodes 3 --hidden 32,32 --epochs-qs 3";
  const std::string checked = run(check, &status);
  EXPECT_EQ(status, 0) << checked;
  EXPECT_NE(checked.find("check: 2 cells rerun, 0 outside their interval"), std::string::npos) << checked;
  EXPECT_TRUE(std::filesystem::exists(dir + "/reach_check.csv"));
  // ... a stored rate the rerun contradicts is named, and the check fails
  {
    std::ifstream in(dir + "/reach.csv");
    std::string text((std::istreambuf_iterator<char>(in)), {});
    const std::string key = "robotiq,quasi_static,fm_cem,";
    const size_t at = text.find(key);
    ASSERT_NE(at, std::string::npos);
    const size_t rate = at + key.size();
    const size_t comma = text.find(',', rate);
    const double stored = std::stod(text.substr(rate, comma - rate));
    text.replace(rate, comma - rate, stored < 50 ? "100.0" : "0.0");
    std::ofstream(dir + "/reach.csv") << text;
  }
  const std::string contradicted = run(check, &status);
  EXPECT_NE(status, 0) << contradicted;
  EXPECT_NE(contradicted.find("fm_cem: stored"), std::string::npos) << contradicted;
  EXPECT_NE(contradicted.find("OUTSIDE"), std::string::npos) << contradicted;
  // without the models (a fresh clone) they are trained again with the study's seeds
  std::filesystem::rename(dir + "/models", dir + "/models.kept");
  const std::string fresh = run(check, &status);
  EXPECT_NE(fresh.find("forward epoch 3/3"), std::string::npos) << fresh;
  EXPECT_NE(fresh.find("check: 2 cells rerun"), std::string::npos) << fresh;
  std::filesystem::remove_all(dir + "/models");
  std::filesystem::rename(dir + "/models.kept", dir + "/models");
  run(cmd + " --merge-only true", &status);  // reach.csv from the cells again
  EXPECT_EQ(status, 0);
  // a kept model that was trained for another group (here: on other data) is trained again, not reused
  std::remove((dir + "/cells/robotiq_quasi_static.csv").c_str());
  std::string other = cmd;
  other.replace(other.find("--transitions-qs 600"), 20, "--transitions-qs 700");
  const std::string third = run(other, &status);
  EXPECT_EQ(status, 0) << third;
  EXPECT_NE(third.find("was trained on 600 transitions, this group explores 700"), std::string::npos) << third;
  EXPECT_EQ(third.find("reusing " + dir), std::string::npos) << third;

  // the planning-budget ablation on the study's models: one row per budget point
  const std::string ablation = std::string(MODEX_CLI) + " eval ablation --out " + dir +
                               " --hand robotiq --setting quasi_static --methods fm_cem --episodes 1";
  const std::string abl = run(ablation, &status);
  ASSERT_EQ(status, 0) << abl;
  std::ifstream abl_csv(dir + "/ablation_budget_robotiq_quasi_static.csv");
  std::string line;
  int rows = -1;  // the header
  while (std::getline(abl_csv, line)) rows += !line.empty();
  EXPECT_EQ(rows, 9) << "5 sample counts and 4 iteration counts";
  // it refuses another hand's models under this hand's name, saying whose they are
  for (const char* kind : {"forward", "inverse"}) {
    std::filesystem::copy_file(dir + "/models/robotiq_quasi_static_" + kind + ".modex",
                               dir + "/models/allegro_quasi_static_" + kind + ".modex",
                               std::filesystem::copy_options::overwrite_existing);
  }
  const std::string wrong = run(std::string(MODEX_CLI) + " eval ablation --out " + dir +
                                    " --hand allegro --setting quasi_static --methods fm_cem --episodes 1",
                                &status);
  EXPECT_NE(status, 0) << wrong;
  EXPECT_NE(wrong.find("is a model of hand 'robotiq', not 'allegro'"), std::string::npos) << wrong;
}

TEST(EvalReach, StudiesListTheirCellsAndRefuseAnIndexOutOfRange) {
  int status = 0;
  const std::string list = run(std::string(MODEX_CLI) +
                                   " eval reach --out /tmp/modex_never --hands robotiq,allegro --settings sequential"
                                   " --list-cells true",
                               &status);
  EXPECT_EQ(status, 0) << list;
  EXPECT_EQ(list, "0\tallegro,sequential\n1\trobotiq,sequential\n");
  const std::string inhand =
      run(std::string(MODEX_CLI) + " eval inhand --out /tmp/modex_never --task reorient8 --method ours,pddm,sac"
                                   " --seeds 0,1 --list-cells true",
          &status);
  EXPECT_EQ(status, 0) << inhand;
  EXPECT_NE(inhand.find("5\treorient8,sac,1\n"), std::string::npos) << inhand;
  for (const std::string& study : {std::string("eval reach --hands robotiq --settings sequential --cell 1"),
                                   std::string("eval inhand --task reorient8 --method pddm --cell -1"),
                                   std::string("eval ablation --hand robotiq --setting sequential --cell 99"),
                                   std::string("ablation data --out /tmp/modex_never.csv --hands robotiq --cell 4")}) {
    const std::string out = run(std::string(MODEX_CLI) + " " + study + " --out /tmp/modex_never", &status);
    EXPECT_NE(status, 0) << study;
    EXPECT_NE(out.find("out of range: this study has"), std::string::npos) << study << ": " << out;
    EXPECT_EQ(out.find("explor"), std::string::npos) << "no work before the check: " << out;
  }
}

// `modex train inhand`: every option is checked before data are read or a net is trained.
TEST(TrainInHand, BadInputIsRefusedNamingItBeforeAnyTraining) {
  int status = 0;
  const std::string cli = std::string(MODEX_CLI) + " train inhand";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "--data FILE"},
      {" --data /nonexistent/data.transitions", "/nonexistent/data.transitions"},
      {" --data /nonexistent/d --method teleport", "pddm_msl"},
      {" --data /nonexistent/d --residual maybe", "--residual must be true or false"},
      {" --data /nonexistent/d --episodes 1 --horizon 0", "horizon must be in [1, 1000]"},
      {" --data /nonexistent/d --threads 0", "--threads"},
      {" --data /nonexistent/d --episodes 1 --protocol mine", "--protocol must be paper or authors, not 'mine'"},
      {" --data /nonexistent/d --bags /nonexistent/a.bag", "--data or --bags, not both"},
      {" --bags /nonexistent/a.bag", "/nonexistent/a.bag"},
      {" --bags /tmp/modex_no_rotation_bags", "a folder without rotation bags"},
  };
  std::filesystem::create_directories("/tmp/modex_no_rotation_bags");  // a rehearsal run folder without its bags
  for (const auto& [args, expect] : cases) {
    const std::string out = run(cli + args, &status);
    EXPECT_NE(status, 0) << args;
    EXPECT_NE(out.find(expect), std::string::npos) << args << ": " << out;
    EXPECT_EQ(out.find("epoch"), std::string::npos) << "no training before the check: " << out;
  }
}

TEST(EvalReach, BadInputIsRefusedBeforeAnyWork) {
  int status = 0;
  for (const std::string& bad : {std::string(" --hands robotic"), std::string(" --methods fm_cem,teleport"),
                                 std::string(" --episodes 0"), std::string(" --settings static")}) {
    const std::string out = run(std::string(MODEX_CLI) + " eval reach --out /tmp/modex_never" + bad, &status);
    EXPECT_NE(status, 0) << bad;
    EXPECT_NE(out.find("error"), std::string::npos) << out;
    EXPECT_EQ(out.find("explor"), std::string::npos) << "no work before the check: " << out;
  }
  // a mistyped option is refused by name, not ignored while a study runs without it
  std::filesystem::remove_all("/tmp/modex_never");
  const std::string typo = run(std::string(MODEX_CLI) + " eval reach --out /tmp/modex_never --episdes 10", &status);
  EXPECT_NE(status, 0) << typo;
  EXPECT_NE(typo.find("unknown option --episdes"), std::string::npos) << typo;
  EXPECT_FALSE(std::filesystem::exists("/tmp/modex_never")) << "no work before the check";
  // --help after a subcommand prints the usage and does nothing else
  const std::string help = run(std::string(MODEX_CLI) + " eval reach --out /tmp/modex_never --help", &status);
  EXPECT_EQ(status, 0) << help;
  EXPECT_NE(help.find("usage: modex <subcommand>"), std::string::npos) << help;
  EXPECT_FALSE(std::filesystem::exists("/tmp/modex_never")) << "--help ran the study";
}

// Each subcommand takes only the options its usage lists: another subcommand's option
// (eval inhand reads --seeds; --seed is reach's, train's, ..) is refused by name, with the
// ones it takes, before any work; what the usage lists for it is still taken.
TEST(Cli, AnOptionOfAnotherSubcommandIsRefusedNamingTheOnesItTakes) {
  int status = 0;
  std::filesystem::remove_all("/tmp/modex_never");
  std::string out = run(std::string(MODEX_CLI) + " eval inhand --out /tmp/modex_never --seed 1", &status);
  EXPECT_NE(status, 0) << out;
  EXPECT_NE(out.find("unknown option --seed for `modex eval inhand`"), std::string::npos) << out;
  EXPECT_NE(out.find("--seeds"), std::string::npos) << "names the ones it takes: " << out;
  EXPECT_FALSE(std::filesystem::exists("/tmp/modex_never")) << "no work before the check";
  out = run(std::string(MODEX_CLI) + " hands --hand allegro", &status);
  EXPECT_NE(status, 0) << out;
  EXPECT_NE(out.find("unknown option --hand for `modex hands` (it takes none)"), std::string::npos) << out;
  out = run(std::string(MODEX_CLI) + " train inhand --data /tmp/modex_never/none --patience 3", &status);
  EXPECT_NE(out.find("unknown option --patience for `modex train inhand`"), std::string::npos) << out;
  // train's model options are taken by what trains through them (reach), and a study's
  // cell options by the studies; a yes/no option is true or false, nothing else
  out = run(std::string(MODEX_CLI) + " reach --hand allegro --patience 3 --episodes 0", &status);
  EXPECT_EQ(out.find("unknown option"), std::string::npos) << out;
  EXPECT_NE(out.find("--episodes must be > 0, got 0"), std::string::npos) << out;
  EXPECT_EQ(out.find("explored"), std::string::npos) << "refused before exploring: " << out;
  out = run(std::string(MODEX_CLI) + " eval inhand --task reorient8 --method ours --list-cells true", &status);
  EXPECT_EQ(status, 0) << out;
  out = run(std::string(MODEX_CLI) + " eval reach --out /tmp/modex_never --quick 1", &status);
  EXPECT_NE(status, 0) << out;
  EXPECT_NE(out.find("--quick must be true or false, not '1'"), std::string::npos) << out;
}

// Every `rosrun modex modex ...` in the README, the docs and the scripts is a command line
// the tool accepts (scripts/check_documented_commands.py, through the tool's
// MODEX_CHECK_OPTIONS_OF): a documented command is never refused.
TEST(Cli, EveryDocumentedCommandLineIsAccepted) {
  int status = 0;
  const std::string root = modex::defaultPackageRoot();
  const std::string out =
      run("python3 " + root + "/scripts/check_documented_commands.py " + MODEX_CLI + " " + root, &status);
  EXPECT_EQ(status, 0) << out;
  EXPECT_NE(out.find(" 0 refused"), std::string::npos) << out;
  EXPECT_EQ(out.find(" 0 documented command lines"), std::string::npos) << "it found the commands: " << out;
  // and a wrong one is named with its file and line
  const std::string bad_root = "/tmp/modex_documented_commands";
  std::filesystem::remove_all(bad_root);
  std::filesystem::create_directories(bad_root + "/docs");
  std::ofstream(bad_root + "/docs/study.md") << "# a study\n\n```bash\nrosrun modex modex eval inhand --task reorient8 \\\n"
                                                "  --seed 1   # resumes seed 1\nrosrun modex modex hands\n```\n";
  const std::string refused = run("python3 " + root + "/scripts/check_documented_commands.py " + MODEX_CLI + " " + bad_root, &status);
  EXPECT_NE(status, 0) << refused;
  EXPECT_NE(refused.find("docs/study.md:4: modex eval inhand: unknown option --seed"), std::string::npos) << refused;
  EXPECT_NE(refused.find("2 documented command lines checked, 1 refused"), std::string::npos) << refused;
  std::filesystem::remove_all(bad_root);
}

// This project's machines set OPENBLAS_CORETYPE=Haswell on AVX-512 CPUs: said, not changed.
TEST(BlasKernel, AWarningOnlyWhenTheVariableHoldsAnAvx512CpuOnANarrowerKernel) {
  EXPECT_NE(blasKernelWarningFor("Haswell", "Haswell", true).find("OPENBLAS_CORETYPE=Haswell runs OpenBLAS's Haswell"),
            std::string::npos);
  EXPECT_NE(blasKernelWarningFor("ZEN", "Zen", true), "");
  EXPECT_NE(blasKernelWarningFor("SapphireRapids", "Prescott", true), "");  // unknown to 0.3.21: fell back
  EXPECT_EQ(blasKernelWarningFor("Haswell", "Haswell", false), "");         // the CPU has nothing wider
  EXPECT_EQ(blasKernelWarningFor(nullptr, "Haswell", true), "");            // OpenBLAS picked for itself
  EXPECT_EQ(blasKernelWarningFor("Haswell", "", true), "");                 // the BLAS is not OpenBLAS
  EXPECT_EQ(blasKernelWarningFor("SkylakeX", "SkylakeX", true), "");
  EXPECT_EQ(blasKernelWarningFor("cooperlake", "Cooperlake", true), "");
}
