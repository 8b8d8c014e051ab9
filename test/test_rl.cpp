// SAC, SAR's synergies and the reach task as an RL environment (issue 17): the
// squashed Gaussian's log-density, the critic target by hand, the target
// critics' Polyak step, the replay buffer, SAC learning a 2-d point-reaching
// task, a run killed and resumed, the reach task's observation, reward and
// episode ends, the policy file, PCA + ICA recovering a known mixing, and bad input.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <random>

#include "modex/core/error.h"
#include "modex/core/explore.h"
#include "modex/rl/inhand_task.h"
#include "modex/rl/policy_file.h"
#include "modex/rl/reach_task.h"
#include "modex/rl/sac_run.h"
#include "modex/rl/synergies.h"
#include "test_seed.h"

using namespace modex;
using namespace modex::rl;
namespace fs = std::filesystem;

namespace {

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("modex_test_rl_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A point in the plane driven towards a goal: observation [position, goal],
// action = a step of up to 0.2 per axis; reward -distance; solved within 0.1
// (terminal); 20 steps.
class PointReach : public RlEnv {
 public:
  int observationDim() const override { return 4; }
  int actionDim() const override { return 2; }
  std::vector<float> reset(std::uint64_t seed) override {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(-1, 1);
    p_ = {u(rng), u(rng)};
    g_ = {u(rng), u(rng)};
    steps_ = 0;
    return obs();
  }
  EnvStep step(const std::vector<float>& a) override {
    if (a.size() != 2) throw Error("PointReach takes 2 actions");
    for (int k = 0; k < 2; ++k) p_[k] = std::clamp(p_[k] + 0.2f * std::clamp(a[k], -1.f, 1.f), -1.5f, 1.5f);
    ++steps_;
    EnvStep s;
    s.error = std::hypot(p_[0] - g_[0], p_[1] - g_[1]);
    s.observation = obs();
    s.reward = static_cast<float>(-s.error);
    s.success = s.error < 0.1;
    s.terminal = s.success;
    s.truncated = !s.terminal && steps_ >= 20;
    return s;
  }

 private:
  std::vector<float> obs() const { return {p_[0], p_[1], g_[0], g_[1]}; }
  std::vector<float> p_{0, 0}, g_{0, 0};
  int steps_ = 0;
};

// Success rate (%) of the deterministic policy over `n` fixed episodes.
double pointSuccess(SacAgent& agent, int n) {
  PointReach env;
  int solved = 0;
  for (int e = 0; e < n; ++e) {
    std::vector<float> o = env.reset(900000 + e);
    for (;;) {
      const EnvStep s = env.step(agent.act(o, true));
      o = s.observation;
      if (s.terminal || s.truncated) {
        solved += s.success;
        break;
      }
    }
  }
  return 100.0 * solved / n;
}

SacConfig smallConfig() {
  SacConfig c;
  c.hidden = {64, 64};
  c.batch_size = 64;
  c.buffer_size = 20000;
  c.learning_starts = 200;
  return c;
}

}  // namespace

TEST(SquashedGaussian, LogProbabilityIsTheDensityOfTheSquashedAction) {
  // A 1-d actor whose output ignores the observation: mean 0.3, log std -0.5 (set on the last layer's bias).
  torch::manual_seed(3);
  SquashedGaussianActor actor(1, 1, std::vector<int>{4});
  {
    torch::NoGradGuard g;
    for (auto& p : actor->parameters()) p.zero_();
    auto last = actor->trunk->layers[actor->trunk->layers->size() - 1]->as<torch::nn::Linear>();
    last->bias[0] = 0.3;
    last->bias[1] = -0.5;
  }
  const int n = 1000000;
  torch::NoGradGuard g;
  auto [a, logp] = actor->sample(torch::zeros({n, 1}));
  ASSERT_TRUE(a.abs().max().item<float>() <= 1.f);
  // histogram of the actions against exp(log p) averaged within each bin
  // E[1{a in B} / p(a)] = |B| for any bin B when p is the density of a: an exact identity,
  // whatever the density does inside the bin (a histogram against p would not be).
  const int bins = 20;
  std::vector<double> count(bins, 0), inverse_density(bins, 0);
  auto pa = a.accessor<float, 2>();
  auto pl = logp.accessor<float, 2>();
  for (int i = 0; i < n; ++i) {
    const int b = std::min(bins - 1, static_cast<int>((pa[i][0] + 1) / 2 * bins));
    count[b] += 1;
    inverse_density[b] += std::exp(-pl[i][0]);
  }
  const double width = 2.0 / bins;
  int checked = 0;
  for (int b = 0; b < bins; ++b) {
    if (count[b] < 10000) continue;  // a relative standard error under 1.5 %
    EXPECT_NEAR(inverse_density[b] / n / width, 1.0, 0.06) << "bin " << b;
    ++checked;
  }
  EXPECT_GE(checked, 8);
  // the deterministic action is tanh(mean)
  EXPECT_NEAR(actor->deterministic(torch::zeros({1, 1})).item<float>(), std::tanh(0.3f), 1e-6);
}

TEST(Sac, CriticTargetOnATinyBatch) {
  // by hand: 1 + 0.9 (min(3, 4) - 0.2 (-1)) = 3.88; terminal: -2; 0.5 + 0.9 (min(-1, -3) - 0.2 (0.5)) = -2.29
  const auto t = softCriticTarget(torch::tensor({1.f, -2.f, 0.5f}).unsqueeze(1), torch::tensor({0.f, 1.f, 0.f}).unsqueeze(1),
                                  torch::tensor({3.f, 5.f, -1.f}).unsqueeze(1), torch::tensor({4.f, 2.f, -3.f}).unsqueeze(1),
                                  torch::tensor({-1.f, 0.5f, 0.5f}).unsqueeze(1), torch::tensor({0.2f}), 0.9);
  ASSERT_EQ(t.sizes(), (std::vector<int64_t>{3, 1}));
  EXPECT_NEAR(t[0][0].item<float>(), 3.88f, 1e-5);
  EXPECT_NEAR(t[1][0].item<float>(), -2.f, 1e-6);
  EXPECT_NEAR(t[2][0].item<float>(), -2.29f, 1e-5);
}

TEST(ReplayBuffer, WrapsRoundAndSerialises) {
  ReplayBuffer b(5, 2, 1);
  for (int i = 0; i < 7; ++i) {
    const float o[2] = {float(i), float(-i)}, o2[2] = {float(i + 1), 0}, a[1] = {0.1f * i};
    b.add(o, a, float(i), o2, i % 2 == 0);
  }
  EXPECT_EQ(b.size(), 5);
  std::mt19937_64 rng(1);
  const auto batch = b.sample(200, rng);
  // only transitions 2..6 remain (0 and 1 were overwritten)
  EXPECT_GE(batch.rewards.min().item<float>(), 2.f);
  EXPECT_LE(batch.rewards.max().item<float>(), 6.f);
  // every row is consistent with itself
  EXPECT_TRUE(torch::allclose(batch.observations.select(1, 0), batch.rewards.squeeze(1)));
  EXPECT_TRUE(torch::allclose(batch.actions.squeeze(1), 0.1 * batch.rewards.squeeze(1)));
  ReplayBuffer c(5, 2, 1);
  c.deserialise(b.serialise(), "test");
  EXPECT_EQ(c.size(), 5);
  EXPECT_EQ(c.serialise(), b.serialise());
  std::string cut = b.serialise();
  cut.resize(cut.size() - 3);
  EXPECT_THROW(c.deserialise(cut, "test"), Error);
  ReplayBuffer other(5, 3, 1);
  try {
    other.deserialise(b.serialise(), "ckpt");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("2-d observations"), std::string::npos) << e.what();
  }
}

TEST(Sac, TargetCriticsFollowByTau) {
  SacConfig c = smallConfig();
  c.learning_starts = 1000000;  // observe() never updates; update() is called by hand
  SacAgent agent(4, 2, c, 1);
  PointReach env;
  std::vector<float> o = env.reset(1);
  for (int i = 0; i < 300; ++i) {
    const auto a = agent.randomAction();
    const EnvStep s = env.step(a);
    agent.observe(o, a, s.reward, s.observation, s.terminal);
    o = s.terminal || s.truncated ? env.reset(i) : s.observation;
  }
  EXPECT_EQ(agent.updates(), 0);
  // targets start equal to the critics; after one update they move by tau of the way to them
  std::vector<torch::Tensor> target_before;
  for (int i = 0; i < 2; ++i) {
    const auto q = agent.critic(i)->parameters(), t = agent.targetCritic(i)->parameters();
    for (size_t k = 0; k < q.size(); ++k) {
      EXPECT_TRUE(torch::equal(q[k], t[k]));
      target_before.push_back(t[k].clone());
    }
  }
  const SacUpdateStats s = agent.update();
  EXPECT_TRUE(std::isfinite(s.critic_loss) && std::isfinite(s.actor_loss));
  EXPECT_EQ(agent.updates(), 1);
  size_t j = 0;
  double moved = 0;
  for (int i = 0; i < 2; ++i) {
    const auto q = agent.critic(i)->parameters(), t = agent.targetCritic(i)->parameters();
    for (size_t k = 0; k < q.size(); ++k, ++j) {
      const torch::Tensor want = (1 - c.tau) * target_before[j] + c.tau * q[k];
      EXPECT_TRUE(torch::allclose(t[k], want, 1e-6, 1e-7));
      moved += (t[k] - target_before[j]).abs().sum().item<double>();
    }
  }
  EXPECT_GT(moved, 0);
  // the entropy coefficient moved from its start (1.0) by one Adam step of lr
  EXPECT_NEAR(std::log(s.entropy_coef), 0.0, 1.01 * c.learning_rate);
  EXPECT_NE(s.entropy_coef, 1.0);
}

TEST(Sac, LearnsToReachAPointAndResumesAfterAKill) {
  // Measured (MODEX_TEST_SEED 0-2, curves to 12,000 steps): deterministic success 4-6 % at the
  // start, 44-76 % at 6,000 steps, 98-100 % from 9,000 on; seeds 3 and 4 pass too. Asserted: under
  // 40 % at the start, >= 70 % at the end (10,500 steps) of the resumed run.
  const std::uint64_t seed = 11 + modex::testing::seedOffset();
  const fs::path dir = freshDir("point");
  PointReach env;
  SacRunConfig run;
  run.total_steps = 10500;
  run.eval_every = 1500;
  run.run_dir = dir.string();
  run.seed = seed;
  const CurveEval eval = [](SacAgent& a, CurvePoint* p) {
    p->success_rate = pointSuccess(a, 50);
    p->error_cm = 0;
  };
  // the first run is stopped after its second curve point
  std::atomic<bool> stop{false};
  int points = 0;
  SacRunResult first;
  {
    SacAgent agent(4, 2, smallConfig(), seed);
    const CurveEval counting = [&](SacAgent& a, CurvePoint* p) {
      eval(a, p);
      if (++points == 2) stop = true;
    };
    first = runSac(env, agent, run, counting, nullptr, &stop);
    EXPECT_FALSE(first.finished);
    ASSERT_EQ(first.curve.size(), 2u);
    EXPECT_EQ(first.curve[0].steps, 0);
    EXPECT_GE(first.curve[1].steps, 1500);
  }
  ASSERT_TRUE(fs::exists(dir / "checkpoint.modex"));
  // a fresh agent resumes from the checkpoint: counters, buffer, curve
  SacAgent agent(4, 2, smallConfig(), seed);
  const SacRunResult second = runSac(env, agent, run, eval);
  EXPECT_TRUE(second.resumed);
  EXPECT_TRUE(second.finished);
  EXPECT_GE(agent.steps(), 10500);
  EXPECT_EQ(agent.buffer().size(), std::min(agent.steps(), smallConfig().buffer_size));
  ASSERT_GE(second.curve.size(), 5u);
  EXPECT_EQ(second.curve[1].steps, first.curve[1].steps);
  EXPECT_LT(second.curve[0].success_rate, 40);
  EXPECT_GE(second.curve.back().success_rate, 70) << "SAC did not learn the point task";
  // the curve file has one row per point
  std::ifstream in(dir / "curve.csv");
  int lines = 0;
  for (std::string l; std::getline(in, l);) ++lines;
  EXPECT_EQ(lines, static_cast<int>(second.curve.size()) + 1);
  // another configuration or seed is refused
  SacConfig other = smallConfig();
  other.batch_size = 32;
  SacAgent wrong(4, 2, other, seed);
  EXPECT_THROW(runSac(env, wrong, run, eval), Error);
  SacRunConfig other_seed = run;
  other_seed.seed = seed + 1;
  SacAgent wrong_seed(4, 2, smallConfig(), seed);
  EXPECT_THROW(runSac(env, wrong_seed, other_seed, eval), Error);
  // a corrupt checkpoint is refused naming the file
  {
    std::fstream f(dir / "checkpoint.modex", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(200);
    f.put('\x5a');
  }
  SacAgent corrupt(4, 2, smallConfig(), seed);
  try {
    runSac(env, corrupt, run, eval);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("checkpoint.modex"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(Sac, RefusesBadInput) {
  SacAgent agent(4, 2, smallConfig(), 1);
  EXPECT_THROW(agent.act({0, 0, 0}, true), Error);
  EXPECT_THROW(agent.act({0, 0, NAN, 0}, true), Error);
  EXPECT_THROW(agent.observe({0, 0, 0, 0}, {0, 0}, NAN, {0, 0, 0, 0}, false), Error);
  EXPECT_THROW(agent.observe({0, 0, 0, 0}, {0}, 0, {0, 0, 0, 0}, false), Error);
  SacConfig bad = smallConfig();
  bad.gamma = 1.0;
  EXPECT_THROW(SacAgent(4, 2, bad, 1), Error);
  PointReach env;
  SacAgent mismatched(5, 2, smallConfig(), 1);
  SacRunConfig run;
  run.run_dir = freshDir("mismatch").string();
  EXPECT_THROW(runSac(env, mismatched, run, [](SacAgent&, CurvePoint*) {}), Error);
  fs::remove_all(run.run_dir);
}

namespace {
struct AllegroReach {
  HandDescription hand = loadHand("allegro");
  std::shared_ptr<const SimModel> sim = SimModel::load(hand);
  TransitionSet data;
  AllegroReach() {
    ExploreConfig e;
    e.setting = Setting::kSequential;
    e.transitions = 400;
    e.seed = 5;
    e.threads = 1;
    data = explore(sim, e);
  }
};
}  // namespace

TEST(ReachTask, ObservationRewardAndEpisodeEnds) {
  AllegroReach r;
  ReachTask task(r.sim, Setting::kSequential, targetPool(r.data), ObservationNormaliser::fromData(r.data));
  EXPECT_EQ(task.observationDim(), 2 * r.hand.state_dim);
  EXPECT_EQ(task.actionDim(), r.hand.action_dim);
  const Eigen::VectorXf far = Eigen::Map<const Eigen::VectorXf>(&r.data.next_states[50 * r.hand.state_dim], r.hand.state_dim);
  std::vector<float> o = task.reset(7, far);
  // the observation is the z-scored fingertips then the z-scored target
  const Eigen::VectorXd tips = task.hand().fingertips();
  const auto& n = task.normaliser();
  for (int k = 0; k < r.hand.state_dim; ++k) {
    EXPECT_NEAR(o[k], (tips[k] - n.mean[k]) / n.std[k], 1e-4);
    EXPECT_NEAR(o[r.hand.state_dim + k], (far[k] - n.mean[k]) / n.std[k], 1e-4);
  }
  // same seed, same start
  EXPECT_EQ(task.reset(7, far), o);
  // reward = -100 x the mean fingertip distance; truncated after 30 steps, not terminal
  EnvStep s;
  int steps = 0;
  do {
    s = task.step(std::vector<float>(r.hand.action_dim, 0.f));
    ++steps;
    const Eigen::VectorXd t = task.hand().fingertips();
    double d = 0;
    for (int i = 0; i < r.hand.state_dim / 3; ++i) d += (t.segment<3>(3 * i) - far.segment<3>(3 * i).cast<double>()).norm();
    d /= r.hand.state_dim / 3;
    EXPECT_NEAR(s.error, d, 1e-6);
    EXPECT_NEAR(s.reward, -100 * d, 1e-4);
  } while (!s.terminal && !s.truncated);
  if (!s.terminal) {
    EXPECT_EQ(steps, 30);
    EXPECT_TRUE(s.truncated);
  }
  EXPECT_THROW(task.step(std::vector<float>(r.hand.action_dim, 0.f)), Error);  // ended
  // a target at the hand's own fingertips after a zero step is solved: terminal, not truncated
  task.reset(8, far);
  task.step(std::vector<float>(r.hand.action_dim, 0.f));
  const Eigen::VectorXf here = task.hand().fingertips().cast<float>();
  task.reset(8, here);
  const EnvStep t = task.step(std::vector<float>(r.hand.action_dim, 0.f));
  EXPECT_TRUE(t.success);
  EXPECT_TRUE(t.terminal);
  EXPECT_FALSE(t.truncated);
  // bad actions and targets are refused, nothing simulated
  task.reset(9, far);
  const double time = task.hand().time();
  EXPECT_THROW(task.step(std::vector<float>(r.hand.action_dim + 1, 0.f)), Error);
  std::vector<float> nan(r.hand.action_dim, 0.f);
  nan[3] = NAN;
  EXPECT_THROW(task.step(nan), Error);
  EXPECT_EQ(task.hand().time(), time);
  EXPECT_THROW(task.reset(9, Eigen::VectorXf::Zero(3)), Error);
}

TEST(ReachTask, PolicyEvaluationAndPolicyFile) {
  AllegroReach r;
  const auto norm = ObservationNormaliser::fromData(r.data);
  ReachTask task(r.sim, Setting::kSequential, targetPool(r.data), norm);
  SacConfig c = smallConfig();
  SacAgent agent(task.observationDim(), task.actionDim(), c, 3);
  const auto targets = plan::drawTargets(r.data, 6, 3);
  const auto summary = evaluateReachPolicy(
      task, [&](const std::vector<float>& o) { return agent.act(o, true); }, targets, 6, 0);
  EXPECT_EQ(summary.episodes, 6);
  for (const auto& ep : summary.per_episode) {
    EXPECT_TRUE(ep.success || ep.steps == 30);
    EXPECT_EQ(ep.success, ep.error_m < r.hand.success_threshold_m);
  }

  // the policy file: the same deterministic actions as the agent, its description read back
  PolicyInfo info;
  info.method = "sac";
  info.hand = r.hand.name;
  info.state_dim = r.hand.state_dim;
  info.action_dim = r.hand.action_dim;
  info.obs_mean = norm.mean;
  info.obs_std = norm.std;
  info.sac = c;
  info.training = {{"steps", 0}};
  const fs::path d = freshDir("policy");
  const std::string path = (d / "allegro_sac.modex").string();
  savePolicy(path, info, agent.actor());
  Policy p = loadPolicy(path);
  EXPECT_EQ(p.info().method, "sac");
  EXPECT_EQ(p.info().hand, "allegro");
  const Eigen::VectorXf tips = task.hand().fingertips().cast<float>();
  const Eigen::VectorXf target = Eigen::Map<const Eigen::VectorXf>(&r.data.next_states[0], r.hand.state_dim);
  std::vector<float> obs(2 * r.hand.state_dim);
  for (int k = 0; k < r.hand.state_dim; ++k) {
    obs[k] = (tips[k] - norm.mean[k]) / norm.std[k];
    obs[r.hand.state_dim + k] = (target[k] - norm.mean[k]) / norm.std[k];
  }
  const auto want = agent.act(obs, true);
  const auto got = p.act(tips, target);
  ASSERT_EQ(got.size(), want.size());
  for (size_t k = 0; k < got.size(); ++k) EXPECT_NEAR(got[k], want[k], 1e-6);
  EXPECT_THROW(p.act(tips, Eigen::VectorXf::Zero(4)), Error);
  EXPECT_THROW(p.checkFor(loadHand("shadow"), Setting::kSequential, path), Error);
  try {
    p.checkFor(r.hand, Setting::kQuasiStatic, path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sequential setting, not quasi_static"), std::string::npos) << e.what();
  }
  p.checkFor(r.hand, Setting::kSequential, path);
  // a corrupt, truncated, missing or wrong-type file is refused naming it
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    f.put('\x01');
  }
  EXPECT_THROW(loadPolicy(path), Error);
  EXPECT_THROW(loadPolicy((d / "none.modex").string()), Error);
  agent.saveCheckpoint((d / "ckpt.modex").string(), {});
  try {
    loadPolicy((d / "ckpt.modex").string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a policy"), std::string::npos) << e.what();
  }
  fs::remove_all(d);
}

TEST(SynergyMap, BlendsDecodedSynergiesWithTheDirectAction) {
  SynergyMap m;
  m.count = 2;
  m.phi = 0.5;
  m.decode = Eigen::MatrixXf::Zero(3, 2);
  m.decode << 1, 0, 0, 1, 1, 1;
  m.offset = Eigen::Vector3f(0.1f, 0, 0);
  EXPECT_EQ(m.agentActionDim(3), 5);
  const auto a = m.handAction({0.4f, 0.2f, 0.f, 1.f, -1.f}, 3);
  EXPECT_NEAR(a[0], 0.5f * 0.5f + 0.f, 1e-6);
  EXPECT_NEAR(a[1], 0.5f * 0.2f + 0.5f, 1e-6);
  EXPECT_NEAR(a[2], 0.5f * 0.6f - 0.5f, 1e-6);
  EXPECT_THROW(m.handAction({0, 0, 0}, 3), Error);
  const SynergyMap back = SynergyMap::fromJson(m.toJson(), "test");
  EXPECT_TRUE(back.decode.isApprox(m.decode));
  EXPECT_EQ(back.handAction({0.4f, 0.2f, 0.f, 1.f, -1.f}, 3), a);
}

TEST(Synergies, RecoverTheSourcesOfMixedActions) {
  // 3 independent uniform sources mixed into 10 actions, plus 1 % noise
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<float> u(-1, 1);
  std::normal_distribution<float> noise(0, 0.01f);
  const int n = 4000, a = 10, k = 3;
  Eigen::MatrixXf mixing(a, k);
  for (int i = 0; i < a; ++i)
    for (int j = 0; j < k; ++j) mixing(i, j) = 0.3f * u(rng);
  Eigen::MatrixXf sources(n, k), actions(n, a);
  for (int r = 0; r < n; ++r) {
    for (int j = 0; j < k; ++j) sources(r, j) = u(rng);
    for (int i = 0; i < a; ++i) actions(r, i) = (mixing.row(i) * sources.row(r).transpose())(0) + 0.1f + noise(rng);
  }
  SynergyConfig c;
  c.variance = 0.95;
  const SynergyMap m = extractSynergies(actions, c);
  ASSERT_EQ(m.count, k);  // the fewest components explaining 95 %
  EXPECT_GT(m.explained_variance.back(), 0.95);
  EXPECT_EQ(m.decode.rows(), a);
  // activations of the recorded actions span [-1, 1] (the min-max scaling) and decode back to them
  const Eigen::MatrixXf y = synergyActivations(m, actions);
  for (int j = 0; j < k; ++j) {
    EXPECT_NEAR(y.col(j).minCoeff(), -1, 0.05);
    EXPECT_NEAR(y.col(j).maxCoeff(), 1, 0.05);
  }
  const Eigen::MatrixXf back = (y * m.decode.transpose()).rowwise() + m.offset.transpose();
  EXPECT_LT((back - actions).cwiseAbs().maxCoeff(), 0.06);
  // ICA, not just PCA: each activation is one source (|correlation| > 0.95), each source found once
  std::vector<int> matched(k, 0);
  for (int j = 0; j < k; ++j) {
    int best = -1;
    double best_r = 0;
    for (int s = 0; s < k; ++s) {
      const Eigen::VectorXd x = y.col(j).cast<double>().array() - y.col(j).cast<double>().mean();
      const Eigen::VectorXd z = sources.col(s).cast<double>().array() - sources.col(s).cast<double>().mean();
      const double r = std::abs(x.dot(z) / (x.norm() * z.norm()));
      if (r > best_r) best_r = r, best = s;
    }
    EXPECT_GT(best_r, 0.95) << "activation " << j;
    ++matched[best];
  }
  EXPECT_EQ(matched, std::vector<int>(k, 1));
  // a fixed count is kept; bad input refused
  c.count = 5;
  EXPECT_EQ(extractSynergies(actions, c).count, 5);
  EXPECT_THROW(extractSynergies(actions.topRows(5), c), Error);
  Eigen::MatrixXf bad = actions;
  bad(7, 2) = NAN;
  EXPECT_THROW(extractSynergies(bad, c), Error);
  EXPECT_THROW(extractSynergies(Eigen::MatrixXf::Constant(100, a, 0.2f), SynergyConfig{}), Error);
}

TEST(Synergies, ATaskActedOnThroughSynergies) {
  PointReach inner;
  SynergyMap m;
  m.count = 1;
  m.phi = 1.0;  // synergies only: the point moves along the diagonal
  m.decode = Eigen::MatrixXf::Constant(2, 1, 1.f);
  m.offset = Eigen::VectorXf::Zero(2);
  SynergyTask task(inner, m);
  EXPECT_EQ(task.actionDim(), 3);
  const auto o = task.reset(3);
  const EnvStep s = task.step({0.5f, -1.f, 1.f});
  EXPECT_NEAR(s.observation[0] - o[0], 0.1f, 1e-6);
  EXPECT_NEAR(s.observation[1] - o[1], 0.1f, 1e-6);
  EXPECT_THROW(task.step({0.5f, 0.f}), Error);
}

TEST(InHandRlTask, ObservationRewardAndDrop) {
  InHandRlTask task("reorient8");
  EXPECT_EQ(task.observationDim(), 24);
  EXPECT_EQ(task.actionDim(), 39);
  const std::vector<float> o = task.reset(3);
  const Eigen::VectorXd s = task.env().state();
  const Eigen::Vector3d goal = task.env().goalPosition();
  // positions relative to the position goal, scaled by 20 per metre; unit axes
  for (int k = 0; k < 18; ++k) EXPECT_NEAR(o[k], (s[k] - goal[k % 3]) * 20, 1e-4) << k;
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(o[18 + k], s.segment<3>(kInHandObjectAxis).normalized()[k], 1e-5);
    EXPECT_NEAR(o[21 + k], task.env().goalAxis()[k], 1e-5);
  }
  // the reward is the paper's, the episode ends by a drop (terminal) or after 50 steps (truncated)
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  EnvStep st;
  int steps = 0;
  do {
    std::vector<float> a(39);
    for (auto& v : a) v = u(rng);
    st = task.step(a);
    ++steps;
    EXPECT_NEAR(st.reward, task.env().outcome().reward, 1e-5);
    EXPECT_EQ(st.terminal, task.env().outcome().dropped);
  } while (!st.terminal && !st.truncated);
  EXPECT_TRUE(st.terminal || steps == 50);
  EXPECT_THROW(task.step(std::vector<float>(39, 0.f)), Error);  // ended
  task.reset(4);
  EXPECT_THROW(task.step(std::vector<float>(38, 0.f)), Error);
  std::vector<float> nan(39, 0.f);
  nan[0] = NAN;
  EXPECT_THROW(task.step(nan), Error);
}
