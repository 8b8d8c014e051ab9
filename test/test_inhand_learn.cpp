// In-hand learning and planning (issue 14): the four models, their files, the
// fast rollout, the cost, the MPC and the online loop, on small data.
#include <gtest/gtest.h>

#include <cstdlib>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <set>

#include "modex/core/error.h"
#include "modex/core/threads.h"
#include "modex/plan/inhand_study.h"

namespace fs = std::filesystem;
using namespace modex;
using learn::InHandMethod;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("modex_test_inhand_learn_" + std::to_string(getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p.parent_path());
  return p;
}

// A hand model of the right kind, random weights, with the provenance pretraining writes.
learn::InternalModel handModel(const std::string& scene = "inhand", int frames = 5, const std::string& hand = "myohand",
                               int state_dim = 15) {
  learn::ModelInfo hi;
  hi.kind = learn::ModelKind::kForward;
  hi.hand = hand;
  hi.state_dim = state_dim;
  hi.action_dim = 39;
  hi.hidden = {32, 32};
  hi.state_mean.assign(state_dim, 0.01f);
  hi.state_std.assign(state_dim, 0.03f);
  hi.provenance = {{"scene", scene}, {"frames_per_step", frames}};
  torch::manual_seed(3);
  return learn::InternalModel(hi, learn::Mlp(hi.inputs(), hi.hidden, hi.outputs()));
}

// Random in-hand episodes: real simulator data, short.
const TransitionSet& randomData() {
  static const TransitionSet data = [] {
    InHandEnv env("reorient8");
    TransitionSet d;
    for (int e = 0; e < 14; ++e) {
      plan::InHandEpisode ep = plan::runInHandEpisode(env, nullptr, 500 + e, e);
      if (e == 0) d = ep.transitions;
      else d.append(ep.transitions);
    }
    return d;
  }();
  return data;
}

learn::InHandTrainConfig quick(InHandMethod m, int epochs = 2) {
  learn::InHandTrainConfig c = learn::defaultInHandTrainConfig(m);
  c.epochs = epochs;
  c.horizon = std::min(c.horizon, 3);  // short random episodes: enough windows
  return c;
}

std::vector<torch::Tensor> snapshot(learn::Mlp& net) {
  std::vector<torch::Tensor> out;
  for (const auto& p : net->parameters()) out.push_back(p.detach().clone());
  return out;
}

double maxChange(learn::Mlp& net, const std::vector<torch::Tensor>& before) {
  double d = 0;
  auto now = net->parameters();
  for (size_t i = 0; i < now.size(); ++i) d = std::max(d, (now[i] - before[i]).abs().max().item<double>());
  return d;
}

std::shared_ptr<learn::LearnedInHandModel> trainedModel(InHandMethod m, const fs::path& file, int epochs = 1,
                                                         bool residual = true, bool velocity = false) {
  learn::InternalModel hand = handModel();
  learn::InHandTrainConfig cfg = quick(m, epochs);
  cfg.residual = residual;
  cfg.velocity_input = velocity;
  learn::InHandLearner l(m, "reorient8", {64, 64}, learn::isFactorized(m) ? &hand : nullptr, cfg);
  l.train(randomData());
  l.saveModel(file.string());
  return std::make_shared<learn::LearnedInHandModel>(learn::loadLearnedInHandModel(file.string()));
}

}  // namespace

// `modex model info` reads what a file is before loading it: an in-hand model's task,
// method and layout; a forward model's kind; anything else refused, naming its type.
TEST(InHandLearn, ModelInfoTellsAnInHandModelFromAHandModel) {
  const fs::path dir = fs::temp_directory_path() / ("modex_info_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path inhand = dir / "pddm.modex", out = dir / "info.txt";
  trainedModel(InHandMethod::kPddm, inhand);
  auto info = [&](const fs::path& file) {
    const int rc = std::system((std::string(MODEX_CLI) + " model info " + file.string() + " > " + out.string() + " 2>&1").c_str());
    std::ifstream in(out);
    return std::make_pair(rc, std::string((std::istreambuf_iterator<char>(in)), {}));
  };
  const auto [rc, text] = info(inhand);
  EXPECT_EQ(rc, 0) << text;
  for (const char* words : {"\"inhand_model\"", "\"reorient8\"", "\"pddm\"", "\"myohand\""}) {
    EXPECT_NE(text.find(words), std::string::npos) << words << " in " << text;
  }
  EXPECT_EQ(text.find("state_mean"), std::string::npos) << "the normalisers are left out";
  const fs::path hand = dir / "hand.modex";
  learn::InternalModel h = handModel();
  learn::saveModel(hand.string(), h.info(), h.net());
  const auto [hand_rc, hand_text] = info(hand);
  EXPECT_EQ(hand_rc, 0) << hand_text;
  EXPECT_NE(hand_text.find("\"forward\""), std::string::npos) << hand_text;
  std::ofstream(dir / "junk.modex") << "not a model file";
  const auto [junk_rc, junk_text] = info(dir / "junk.modex");
  EXPECT_NE(junk_rc, 0);
  EXPECT_NE(junk_text.find("junk.modex"), std::string::npos) << junk_text;
  fs::remove_all(dir);
}

TEST(InHandLearn, RandomEpisodesAreInHandData) {
  const TransitionSet& d = randomData();
  EXPECT_NO_THROW(learn::checkInHandData(d, "random episodes"));
  EXPECT_GT(d.size(), 14u);
  EXPECT_EQ(d.state_dim, 21);
  EXPECT_EQ(d.action_dim, 39);
}

// The loop retrains its warm-started net on growing data: an episode held out once
// must stay held out, or the "held-out" errors are measured on trained-on episodes.
TEST(InHandLearn, HeldOutEpisodesStayHeldOutAsTheDataGrow) {
  auto episodes = [](int first, int count) {
    TransitionSet d;
    d.hand = "myohand";
    d.state_dim = 2;
    d.action_dim = 1;
    for (int e = first; e < first + count; ++e)
      for (int t = 0; t < 3; ++t) {
        const float s[2] = {float(e), float(t)}, a[1] = {0.5f}, n[2] = {float(e), float(t + 1)};
        d.add(e, t, s, a, n);
      }
    return d;
  };
  auto heldIds = [](const TransitionSet& held) { return std::set<std::int32_t>(held.episodes.begin(), held.episodes.end()); };
  TransitionSet data = episodes(0, 200), train, held;
  splitByEpisodeStable(data, 0.1, 7, &train, &held);
  const std::set<std::int32_t> first = heldIds(held);
  EXPECT_GE(first.size(), 10u);  // about 20 of 200
  EXPECT_LE(first.size(), 30u);
  EXPECT_EQ(train.size() + held.size(), data.size());
  for (auto e : train.episodes) EXPECT_EQ(first.count(e), 0u) << "episode " << e << " on both sides";
  TransitionSet again_train, again_held;
  splitByEpisodeStable(data, 0.1, 7, &again_train, &again_held);
  EXPECT_EQ(heldIds(again_held), first) << "deterministic";

  data.append(episodes(0, 100));  // new episodes, numbered past the old ones
  splitByEpisodeStable(data, 0.1, 7, &train, &held);
  const std::set<std::int32_t> grown = heldIds(held);
  for (auto e : first) EXPECT_EQ(grown.count(e), 1u) << "episode " << e << " left the held-out set";
  EXPECT_GT(grown.size(), first.size());
  for (auto e : train.episodes) EXPECT_EQ(grown.count(e), 0u);

  // another seed holds out others; two episodes always give one on each side
  TransitionSet other_train, other_held;
  splitByEpisodeStable(episodes(0, 200), 0.1, 8, &other_train, &other_held);
  EXPECT_NE(heldIds(other_held), first);
  for (int e = 0; e < 50; ++e) {
    splitByEpisodeStable(episodes(e, 2), 0.1, e, &train, &held);
    EXPECT_EQ(heldIds(held).size(), 1u);
    EXPECT_EQ(heldIds(train).size(), 1u);
  }
}

TEST(InHandLearn, OursKeepsTheHandModelFrozenAndEnd2EndTrainsIt) {
  learn::InternalModel hand = handModel();
  for (InHandMethod m : {InHandMethod::kOurs, InHandMethod::kOursEnd2End}) {
    learn::InHandLearner l(m, "reorient8", {64, 64}, &hand, quick(m));
    const auto hand_before = snapshot(l.net()->hand);
    const auto ext_before = snapshot(l.net()->external);
    const auto r = l.train(randomData());
    EXPECT_TRUE(std::isfinite(r.train_loss) && std::isfinite(r.validation_loss));
    EXPECT_GT(maxChange(l.net()->external, ext_before), 1e-5) << learn::inhandMethodName(m);
    if (m == InHandMethod::kOurs) {
      EXPECT_EQ(maxChange(l.net()->hand, hand_before), 0.0) << "the frozen hand model changed";
    } else {
      EXPECT_GT(maxChange(l.net()->hand, hand_before), 1e-5) << "end2end did not train the hand model";
    }
  }
  // the caller's hand model is copied, never trained in place
  learn::InternalModel fresh = handModel();
  auto a = hand.net()->parameters(), b = fresh.net()->parameters();
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::equal(a[i], b[i]));
}

TEST(InHandLearn, TrainingLowersTheLossAndWarmStarts) {
  learn::InHandLearner l(InHandMethod::kPddmMsl, "reorient8", {64, 64}, nullptr, quick(InHandMethod::kPddmMsl, 3));
  const double first = l.train(randomData()).validation_loss;
  const double second = l.train(randomData()).validation_loss;  // continues from the first
  EXPECT_LT(second, first);
  EXPECT_EQ(l.trainCalls(), 2);
  // a callback sees every epoch and may stop the training (trainer_node's cancel)
  std::vector<int> seen;
  const auto r = l.train(randomData(), false, [&](int epoch, int epochs, double loss, double) {
    seen.push_back(epoch);
    EXPECT_EQ(epochs, 3);
    EXPECT_TRUE(std::isfinite(loss));
    return epoch < 2;
  });
  EXPECT_EQ(seen, (std::vector<int>{1, 2}));
  EXPECT_EQ(r.epochs, 2);
  EXPECT_TRUE(r.stopped);
}

TEST(InHandLearn, HandModelsOfAnotherKindAreRefusedNamingTheMismatch) {
  auto refused = [](const learn::InternalModel& h, const std::string& words) {
    try {
      learn::InHandLearner l(InHandMethod::kOurs, "reorient8", {64}, &h, quick(InHandMethod::kOurs));
      ADD_FAILURE() << "accepted a hand model that should be refused (" << words << ")";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  refused(handModel("inhand", 5, "allegro"), "'allegro'");
  refused(handModel("inhand", 5, "myohand", 12), "state 12");
  refused(handModel("", 5), "palm-up");         // a reach model: another pose and frame
  refused(handModel("inhand", 10), "10 frames");  // another step length
  EXPECT_THROW(learn::InHandLearner(InHandMethod::kOurs, "reorient8", {64}, nullptr, quick(InHandMethod::kOurs)),
               Error);
}

TEST(InHandLearn, ReachDataAreRefused) {
  TransitionSet reach;
  reach.hand = "myohand";
  reach.state_dim = 15;
  reach.action_dim = 39;
  std::vector<float> s(15, 0.f), a(39, 0.f);
  for (int t = 0; t < 20; ++t) reach.add(t / 10, t % 10, s.data(), a.data(), s.data());
  learn::InHandLearner l(InHandMethod::kPddm, "reorient8", {64}, nullptr, quick(InHandMethod::kPddm));
  try {
    l.train(reach);
    FAIL() << "reach data accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not in-hand data"), std::string::npos) << e.what();
  }
}

TEST(InHandLearn, ModelFilesDescribeThemselvesAndPredictAsTrained) {
  const fs::path file = scratch("ours.modex");
  learn::InternalModel hand = handModel();
  learn::InHandLearner l(InHandMethod::kOurs, "reorient8", {64, 64}, &hand, quick(InHandMethod::kOurs, 1));
  l.train(randomData());
  l.saveModel(file.string());
  learn::LearnedInHandModel m = learn::loadLearnedInHandModel(file.string());
  EXPECT_EQ(m.info.method, InHandMethod::kOurs);
  EXPECT_EQ(m.info.task, "reorient8");
  EXPECT_EQ(m.info.hand_model.value("hand", ""), "myohand");  // the hand model it was built on
  EXPECT_EQ(m.info.hand_model["provenance"].value("scene", ""), "inhand");
  EXPECT_TRUE(m.info.training.value("hand_frozen", false));
  const TransitionSet& d = randomData();
  const torch::Tensor s = torch::from_blob(const_cast<float*>(d.states.data()), {8, 21}).clone();
  const torch::Tensor a = torch::from_blob(const_cast<float*>(d.actions.data()), {8, 39}).clone();
  torch::NoGradGuard no_grad;
  l.net()->eval();
  const torch::Tensor mean = torch::tensor(l.info().state_mean), sd = torch::tensor(l.info().state_std);
  const torch::Tensor want = l.net()->forward((s - mean) / sd, a) * sd + mean;
  EXPECT_TRUE(torch::allclose(m.predictNext(s, a), want, 1e-5, 1e-6));

  // a checkpoint, a truncated file and a missing one are refused with what they are
  const fs::path ckpt = scratch("ours.ckpt");
  l.save(ckpt.string());
  EXPECT_THROW(learn::loadLearnedInHandModel(ckpt.string()), Error);
  learn::InHandLearner back = learn::InHandLearner::restore(ckpt.string());
  EXPECT_EQ(back.trainCalls(), 1);
  EXPECT_THROW(learn::InHandLearner::restore(file.string()), Error);
  {
    std::ifstream in(file, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  EXPECT_THROW(learn::loadLearnedInHandModel(file.string()), Error);
  EXPECT_THROW(learn::loadLearnedInHandModel("/nonexistent/model.modex"), Error);
}

TEST(InHandPlan, FastRolloutMatchesTheNetworkForEveryMethodAndThreadCount) {
  const TransitionSet& d = randomData();
  for (InHandMethod m : {InHandMethod::kOurs, InHandMethod::kPddm}) for (bool residual : {true, false}) {
    auto model = trainedModel(m, scratch(learn::inhandMethodName(m) + ".modex"), 1, residual);
    ASSERT_EQ(model->info.residual, residual) << "the file says what the net predicts";
    const torch::Tensor start = torch::from_blob(const_cast<float*>(d.states.data()), {21}).clone();
    torch::manual_seed(1);
    const torch::Tensor actions = torch::rand({37, 4, 39}) * 2 - 1;
    // reference: the network step by step on the same inputs
    torch::Tensor s = start.reshape({1, -1}).expand({37, 21}).contiguous();
    std::vector<torch::Tensor> ref;
    for (int t = 0; t < 4; ++t) {
      s = model->predictNext(s, actions.select(1, t));
      ref.push_back(s);
    }
    const torch::Tensor want = torch::stack(ref, 1);
    for (int threads : {1, 2, 3}) {
      plan::InHandDynamics dyn(model, threads);
      torch::Tensor traj;
      dyn.rollout(start, actions, &traj);
      EXPECT_TRUE(torch::allclose(traj, want, 1e-4, 1e-5))
          << learn::inhandMethodName(m) << (residual ? " residual" : " absolute") << " threads " << threads
          << ": max diff "
          << (traj - want).abs().max().item<double>();
    }
  }
}

TEST(InHandPlan, CostRewardsAlignmentAndPenalisesDrops) {
  const Eigen::Vector3d goal_pos(0, 0, 0), goal_axis(0, 0, 1);
  plan::InHandCost cost(goal_pos, goal_axis);
  torch::Tensor traj = torch::zeros({3, 2, 21});
  traj.select(0, 0).slice(1, 18, 21).copy_(torch::tensor({0.f, 0.f, 2.f}).expand({2, 3}));  // aligned (scaled axis)
  traj.select(0, 1).slice(1, 18, 21).copy_(torch::tensor({1.f, 0.f, 0.f}).expand({2, 3}));  // 90 degrees off
  traj.select(0, 2).slice(1, 18, 21).copy_(torch::tensor({0.f, 0.f, 1.f}).expand({2, 3}));
  traj.select(0, 2).slice(1, 15, 18).copy_(torch::tensor({0.1f, 0.f, 0.f}).expand({2, 3}));  // aligned, dropped
  const torch::Tensor c = cost.evaluate(traj, torch::zeros({3, 2, 39}));
  const double g = 0.98;
  EXPECT_NEAR(c[0].item<double>(), -(1 + g), 1e-5);
  EXPECT_NEAR(c[1].item<double>(), 0.0, 1e-5);
  EXPECT_NEAR(c[2].item<double>(), (0.1 - 1 + 5) * (1 + g), 1e-5);
  plan::InHandCost authors(goal_pos, goal_axis, plan::InHandCostConfig::authors());
  EXPECT_NEAR(authors.evaluate(traj, torch::zeros({3, 2, 39}))[2].item<double>(), (-1 + 5) * (1 + g), 1e-5);
}

TEST(InHandPlan, MpcGivesBoundedFiniteActionsAndRefusesBadStates) {
  auto model = trainedModel(InHandMethod::kPddm, scratch("mpc.modex"));
  plan::PlannerConfig cfg = plan::inhandPlannerConfig();
  cfg.samples = 64;
  plan::InHandMpc mpc(model, cfg);
  InHandEnv env("reorient8");
  const Eigen::VectorXd s = env.reset(3);
  plan::PlanResult r;
  const Eigen::VectorXd a = mpc.act(s, env.goalPosition(), env.goalAxis(), &r);
  ASSERT_EQ(a.size(), 39);
  EXPECT_TRUE(a.allFinite());
  EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0);
  EXPECT_EQ(r.samples_used, 64 * 3);
  Eigen::VectorXd bad = s;
  bad[16] = NAN;
  EXPECT_THROW(mpc.act(bad, env.goalPosition(), env.goalAxis()), Error);
  EXPECT_THROW(mpc.act(s.head(15), env.goalPosition(), env.goalAxis()), Error);
  EXPECT_THROW(mpc.act(s, env.goalPosition(), Eigen::Vector3d::Zero()), Error);
}

// SIM+CEM's rollouts are the environment's own steps, from the live episode's
// state, and leave that episode untouched; any thread count gives the same.
TEST(InHandPlan, SimRolloutIsTheEnvironmentsOwnStepsAndLeavesTheEpisodeAlone) {
  InHandEnv env("reorient8");
  env.reset(5, "capsule_large");
  for (int t = 0; t < 3; ++t) env.step(Eigen::VectorXd::Constant(39, 0.3));  // a state with velocities
  const Eigen::VectorXd before = env.state();
  const int n = 5, h = 4;
  torch::manual_seed(11);
  const torch::Tensor actions = torch::rand({n, h, 39}) * 2 - 1;
  torch::Tensor traj1, traj3;
  plan::InHandSimDynamics one(&env, 1), three(&env, 3);
  one.rollout(torch::zeros({21}), actions, &traj1);
  three.rollout(torch::zeros({21}), actions, &traj3);
  ASSERT_EQ(traj1.sizes(), (std::vector<int64_t>{n, h, 21}));
  EXPECT_TRUE(torch::equal(traj1, traj3));
  EXPECT_EQ(env.state(), before);
  EXPECT_EQ(env.steps(), 3);
  // sample 2 executed for real gives the same states
  for (int t = 0; t < h; ++t) {
    const torch::Tensor at = actions[2][t].to(torch::kFloat64).contiguous();
    const InHandStep st = env.step(Eigen::Map<const Eigen::VectorXd>(at.data_ptr<double>(), 39));
    for (int k = 0; k < 21; ++k) EXPECT_NEAR(traj1[2][t][k].item<float>(), st.state[k], 1e-6) << "step " << t;
  }
  // another variant after a reset: the workers follow the episode's model
  env.reset(6, "box_small");
  one.rollout(torch::zeros({21}), actions, &traj1);
  EXPECT_NEAR(traj1[0][0][17].item<float>(), env.state()[17], 0.01);  // the small box's height, not the capsule's
  EXPECT_THROW(plan::InHandSimDynamics(nullptr, 1), Error);
}

TEST(InHandLoop, SimCemRowIsWellFormedAndResumable) {
  plan::InHandLoopConfig cfg;
  cfg.task = "reorient8";
  cfg.planner_episodes = 2;
  cfg.planner.samples = 16;
  cfg.planner.iterations = 1;
  cfg.planner.horizon = 2;
  cfg.planner.elites = 4;
  cfg.env.max_steps = 4;
  cfg.run_dir = scratch("simcem").string();
  std::atomic<bool> stop{false};
  int calls = 0;
  auto progress = [&](const plan::InHandProgress&) {
    if (++calls == 1) stop = true;  // polled before the next episode: the first one runs
  };
  plan::InHandIterationRow r = plan::runInHandSimCem(cfg, 2, progress, &stop);
  EXPECT_EQ(r.episodes, 1);
  r = plan::runInHandSimCem(cfg, 2);  // resumes: the second episode only
  EXPECT_EQ(r.episodes, 2);
  EXPECT_EQ(r.method, "sim_cem");
  EXPECT_EQ(r.transitions, 0);
  EXPECT_GE(r.success_rate, 0.0);
  EXPECT_LE(r.success_rate, 1.0);
  EXPECT_GT(r.ms_per_plan_step, 0.0);
  EXPECT_TRUE(std::isfinite(r.task_reward));
  cfg.planner.samples = 32;  // another configuration: refused
  EXPECT_THROW(plan::runInHandSimCem(cfg, 1), Error);
}

TEST(InHandLoop, TwoIterationsRunEndToEndAndResumeAfterAStop) {
  const fs::path dir = scratch("loop");
  const fs::path hand_file = scratch("hand.modex");
  {
    plan::InHandHandPretrainConfig hc;
    hc.transitions = 300;
    hc.epochs = 1;
    const auto r = plan::pretrainInHandHandModel(hc, hand_file.string());
    EXPECT_EQ(r.info.provenance.value("scene", ""), "inhand");
    EXPECT_EQ(r.info.provenance.value("frames_per_step", 0), 5);
    EXPECT_EQ(r.info.state_dim, 15);
  }
  plan::InHandLoopConfig c;
  c.task = "reorient8";
  c.method = InHandMethod::kOurs;
  c.iterations = 2;
  c.initial_random_episodes = 6;
  c.planner_episodes = 2;
  c.random_episodes = 1;
  c.hidden = {64, 64};
  c.train = quick(InHandMethod::kOurs, 1);
  c.planner.samples = 48;
  c.hand_model_path = hand_file.string();
  c.run_dir = dir.string();
  // stop after the random phase and a planner episode, as a kill between episodes would
  std::atomic<bool> stop{false};
  int planner_reports = 0;
  auto rows = plan::runInHandLoop(c, [&](const plan::InHandProgress& p) {
    if (p.phase == "rollouts" && ++planner_reports == 2) stop = true;
  }, &stop);
  EXPECT_TRUE(rows.empty());
  std::vector<size_t> seen;
  rows = plan::runInHandLoop(c, nullptr, nullptr, [&](const std::vector<plan::InHandIterationRow>& rs) {
    seen.push_back(rs.size());
  });
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(seen, (std::vector<size_t>{1, 2}));
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(rows[i].iteration, i);
    EXPECT_EQ(rows[i].episodes, 2);
    EXPECT_EQ(rows[i].method, "ours");
    EXPECT_GE(rows[i].success_rate, 0.0);
    EXPECT_LE(rows[i].success_rate, 1.0);
    EXPECT_TRUE(std::isfinite(rows[i].task_reward));
    EXPECT_GT(rows[i].ms_per_plan_step, 0.0);
  }
  EXPECT_GT(rows[1].transitions, rows[0].transitions);  // the second model saw the first iteration's data
  const TransitionSet data = plan::loadTransitions((dir / "data.transitions").string());
  // every episode kept once: 6 random + 2 iterations x 3, ids distinct
  std::set<int> episodes(data.episodes.begin(), data.episodes.end());
  EXPECT_EQ(episodes.size(), 12u);
  EXPECT_EQ(plan::inhandCsvLine(rows[0]).substr(0, 17), "reorient8,ours,0,");
  // a finished run does nothing more; another configuration is refused
  EXPECT_EQ(plan::runInHandLoop(c).size(), 2u);
  c.planner_episodes = 3;
  EXPECT_THROW(plan::runInHandLoop(c), Error);
}

TEST(InHandLoop, UnknownTasksAndMethodsListTheKnownOnes) {
  try {
    learn::parseInHandMethod("sac");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ours, ours_end2end, pddm, pddm_msl"), std::string::npos);
  }
  plan::InHandLoopConfig c;
  c.task = "reorient9";
  c.run_dir = scratch("bad").string();
  try {
    plan::runInHandLoop(c);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("reorient8"), std::string::npos) << e.what();
  }
}

// Measurement, not run by CI (--gtest_also_run_disabled_tests): how far MPC on a
// model trained on random data turns the object towards its goal, against random actions.
TEST(InHandPlan, DISABLED_MeasureTowardsTheGoal) {
  const int episodes = std::getenv("EPISODES") ? std::atoi(std::getenv("EPISODES")) : 40;
  const int epochs = std::getenv("EPOCHS") ? std::atoi(std::getenv("EPOCHS")) : 15;
  const int steps = std::getenv("STEPS") ? std::atoi(std::getenv("STEPS")) : 15;
  const int samples = std::getenv("SAMPLES") ? std::atoi(std::getenv("SAMPLES")) : 300;
  const std::string method = std::getenv("METHOD") ? std::getenv("METHOD") : "pddm_msl";
  InHandEnv env("reorient8");
  TransitionSet d;
  for (int e = 0; e < episodes; ++e) {
    plan::InHandEpisode ep = plan::runInHandEpisode(env, nullptr, 900 + e, e);
    if (e == 0) d = ep.transitions;
    else d.append(ep.transitions);
  }
  const InHandMethod m = learn::parseInHandMethod(method);
  learn::InHandTrainConfig tc = learn::defaultInHandTrainConfig(m);
  tc.epochs = epochs;
  tc.horizon = std::min(tc.horizon, 3);
  std::unique_ptr<learn::InternalModel> hand;
  if (learn::isFactorized(m)) {
    hand = std::make_unique<learn::InternalModel>(learn::loadModel(std::getenv("HAND_MODEL")));
  }
  learn::InHandLearner l(m, "reorient8", learn::defaultInHandHidden(m, "reorient8"), hand.get(), tc);
  const auto rep = l.train(d);
  const fs::path file = scratch("measure.modex");
  l.saveModel(file.string());
  auto model = std::make_shared<learn::LearnedInHandModel>(learn::loadLearnedInHandModel(file.string()));
  plan::PlannerConfig cfg = plan::inhandPlannerConfig();
  cfg.samples = samples;
  plan::InHandMpc mpc(model, cfg);
  std::printf("data %zu transitions, object error %.2f cm\n", d.size(), 100 * rep.validation_object_mae_m);
  double gain_mpc = 0, gain_rand = 0;
  int better = 0;
  for (int k = 0; k < 8; ++k) {
    double g[2];
    for (int which = 0; which < 2; ++which) {
      Eigen::VectorXd s = env.reset(2000 + k);
      const double c0 = env.outcome().cos;
      std::mt19937_64 rng(k);
      std::uniform_real_distribution<double> u(-1, 1);
      double best = c0;
      for (int t = 0; t < steps && !env.done(); ++t) {
        Eigen::VectorXd a(39);
        if (which == 0) a = mpc.act(s, env.goalPosition(), env.goalAxis());
        else for (int i = 0; i < 39; ++i) a[i] = u(rng);
        const InHandStep st = env.step(a);
        s = st.state;
        if (!st.outcome.dropped) best = std::max(best, st.outcome.cos);
      }
      g[which] = env.outcome().dropped ? -1 : env.outcome().cos - c0;
      std::printf("  seed %d %s start %.3f final %.3f best %.3f dropped %d\n", k, which ? "random" : "mpc   ", c0,
                  env.outcome().cos, best, env.outcome().dropped);
    }
    gain_mpc += g[0];
    gain_rand += g[1];
    better += g[0] > g[1];
  }
  std::printf("mean gain mpc %.3f random %.3f, mpc better in %d of 8\n", gain_mpc / 8, gain_rand / 8, better);
}

// Residual nets (the default) predict the change: with the last layer zeroed the object does not
// move (factorized: the hand goes where the hand model says); files written before the field
// existed read as absolute.
TEST(InHandLearn, AResidualNetPredictsTheChangeAndOldFilesAreAbsolute) {
  const TransitionSet& d = randomData();
  learn::InternalModel hand = handModel();
  for (InHandMethod m : {InHandMethod::kOurs, InHandMethod::kPddm}) {
    learn::InHandLearner l(m, "reorient8", {32}, learn::isFactorized(m) ? &hand : nullptr, quick(m, 1));
    l.train(d);
    ASSERT_TRUE(l.info().residual);
    {
      torch::NoGradGuard no_grad;
      auto params = l.net()->external->parameters();
      params[params.size() - 1].zero_();
      params[params.size() - 2].zero_();
    }
    const fs::path file = scratch("residual_" + learn::inhandMethodName(m) + ".modex");
    l.saveModel(file.string());
    auto model = learn::loadLearnedInHandModel(file.string());
    const torch::Tensor s = torch::from_blob(const_cast<float*>(d.states.data()), {4, 21}).clone();
    const torch::Tensor a = torch::from_blob(const_cast<float*>(d.actions.data()), {4, 39}).clone();
    const torch::Tensor next = model.predictNext(s, a);
    EXPECT_TRUE(torch::allclose(next.slice(1, 15), s.slice(1, 15), 1e-4, 1e-5)) << learn::inhandMethodName(m);
    if (!learn::isFactorized(m)) {
      EXPECT_TRUE(torch::allclose(next, s, 1e-4, 1e-5));
    } else {
      EXPECT_FALSE(torch::allclose(next.slice(1, 0, 15), s.slice(1, 0, 15), 1e-4, 1e-5))
          << "the fingertips move as the hand model predicts";
    }
    nlohmann::json old = model.info.toJson();
    old.erase("residual");
    EXPECT_FALSE(learn::InHandModelInfo::fromJson(old, "an old file").residual);
  }
}

// ---------------------------------------------------------------- velocity input
// The 21-d state has no velocities. A velocity-input net also sees the state's change
// over the previous step; its file says so, the fast rollout feeds it its own
// predicted changes, and the MPC hands it the change between its last two states.
TEST(InHandPlan, AVelocityInputModelRollsOutAsItsNetworkAndTheMpcFeedsItTheLastChange) {
  const TransitionSet& d = randomData();
  for (InHandMethod m : {InHandMethod::kOurs, InHandMethod::kPddm}) {
    const fs::path file = scratch("velocity_" + learn::inhandMethodName(m) + ".modex");
    auto model = trainedModel(m, file, 1, true, true);
    ASSERT_TRUE(model->info.velocity_input) << "the file says the net sees the velocity";
    ASSERT_EQ(model->info.velocity_std.size(), 21u);
    for (float v : model->info.velocity_std) EXPECT_GT(v, 0.f);
    nlohmann::json old = model->info.toJson();
    old.erase("velocity_input");
    old.erase("velocity_std");
    EXPECT_FALSE(learn::InHandModelInfo::fromJson(old, "an old file").velocity_input);
    nlohmann::json broken = model->info.toJson();
    broken["velocity_std"] = std::vector<float>(5, 1.f);
    EXPECT_THROW(learn::InHandModelInfo::fromJson(broken, "a broken file"), Error);

    // reference: the network step by step, each step's velocity the change it predicted
    const torch::Tensor start = torch::from_blob(const_cast<float*>(d.states.data() + 21), {21}).clone();
    const torch::Tensor before = torch::from_blob(const_cast<float*>(d.states.data()), {21}).clone();
    torch::manual_seed(2);
    const torch::Tensor actions = torch::rand({23, 4, 39}) * 2 - 1;
    torch::Tensor prev = before.reshape({1, -1}).expand({23, 21}).contiguous();
    torch::Tensor s = start.reshape({1, -1}).expand({23, 21}).contiguous();
    std::vector<torch::Tensor> ref;
    for (int t = 0; t < 4; ++t) {
      const torch::Tensor next = model->predictNext(s, actions.select(1, t), prev);
      prev = s;
      s = next;
      ref.push_back(s);
    }
    const torch::Tensor want = torch::stack(ref, 1);
    const Eigen::VectorXd change = Eigen::Map<const Eigen::VectorXf>(start.data_ptr<float>(), 21).cast<double>() -
                                   Eigen::Map<const Eigen::VectorXf>(before.data_ptr<float>(), 21).cast<double>();
    for (int threads : {1, 2}) {
      plan::InHandDynamics dyn(model, threads);
      ASSERT_TRUE(dyn.velocityInput());
      dyn.setStartVelocity(change);
      torch::Tensor traj;
      dyn.rollout(start, actions, &traj);
      EXPECT_TRUE(torch::allclose(traj, want, 1e-4, 1e-5))
          << learn::inhandMethodName(m) << " threads " << threads << ": max diff "
          << (traj - want).abs().max().item<double>();
      // at rest (no start velocity) the prediction differs: the input is used
      dyn.setStartVelocity(Eigen::VectorXd::Zero(21));
      torch::Tensor rest;
      dyn.rollout(start, actions, &rest);
      EXPECT_FALSE(torch::allclose(rest, want, 1e-4, 1e-5)) << learn::inhandMethodName(m);
      EXPECT_THROW(dyn.setStartVelocity(Eigen::VectorXd::Zero(20)), Error);
      EXPECT_THROW(dyn.setStartVelocity(Eigen::VectorXd::Constant(21, NAN)), Error);
    }

    // the MPC: zero at an episode's first step, then the change between two calls
    plan::PlannerConfig cfg = plan::inhandPlannerConfig();
    cfg.samples = 32;
    plan::InHandMpc mpc(model, cfg);
    InHandEnv env("reorient8");
    const Eigen::VectorXd s0 = env.reset(4);
    const torch::Tensor sd = torch::tensor(model->info.state_std).reshape({1, -1});
    mpc.act(s0, env.goalPosition(), env.goalAxis());
    EXPECT_EQ(mpc.dynamics().startVelocityNormalised().abs().max().item<double>(), 0.0);
    const Eigen::VectorXd s1 = env.step(Eigen::VectorXd::Constant(39, 0.5)).state;
    mpc.act(s1, env.goalPosition(), env.goalAxis());
    const Eigen::VectorXf c = (s1 - s0).cast<float>();
    const torch::Tensor expected = torch::from_blob(const_cast<float*>(c.data()), {1, 21}) / sd;
    EXPECT_TRUE(torch::allclose(mpc.dynamics().startVelocityNormalised(), expected, 1e-4, 1e-6));
    EXPECT_GT(expected.abs().max().item<double>(), 0.0) << "the hand moved";
    mpc.reseed(5);  // a new episode: s1 is forgotten (else the change to s0 would be seen)
    mpc.act(s0, env.goalPosition(), env.goalAxis());
    EXPECT_EQ(mpc.dynamics().startVelocityNormalised().abs().max().item<double>(), 0.0);
    mpc.resetEpisode();  // and s0 here
    mpc.act(s1, env.goalPosition(), env.goalAxis());
    EXPECT_EQ(mpc.dynamics().startVelocityNormalised().abs().max().item<double>(), 0.0);
    mpc.act(s0, env.goalPosition(), env.goalAxis());
    EXPECT_GT(mpc.dynamics().startVelocityNormalised().abs().max().item<double>(), 0.0);
    mpc.forgetPreviousState();  // a held step (planner_node's ~rotate on a lost tag)
    mpc.act(s1, env.goalPosition(), env.goalAxis());
    EXPECT_EQ(mpc.dynamics().startVelocityNormalised().abs().max().item<double>(), 0.0);
  }
  // a checkpoint keeps it: a resumed run goes on with the same inputs
  learn::InHandTrainConfig cfg = quick(InHandMethod::kPddm, 1);
  cfg.velocity_input = true;
  learn::InHandLearner l(InHandMethod::kPddm, "reorient8", {16}, nullptr, cfg);
  l.train(d);
  const fs::path ckpt = scratch("velocity.ckpt");
  l.save(ckpt.string());
  learn::InHandLearner back = learn::InHandLearner::restore(ckpt.string());
  EXPECT_TRUE(back.info().velocity_input);
  EXPECT_TRUE(back.config().velocity_input);
  EXPECT_EQ(back.info().velocity_std, l.info().velocity_std);
}

// Momentum the state alone cannot show: in every episode the state drifts at a
// constant rate of its own, unseen in any single state. A net given the last step's
// change predicts the next state; the same net without it can only guess. (Many short
// episodes: with few, a net memorises each episode's drift by where it is. Measured,
// seeds 11-13: velocity input 0.39-0.42 of "nothing moves" and 0.33-0.36 of state only,
// which is 1.14-1.18 of "nothing moves".)
TEST(InHandLearn, AVelocityInputPredictsMotionTheStateAloneCannotShow) {
  for (std::uint64_t seed : {11}) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> where(0.f, 0.02f), drift(0.f, 0.002f);
    std::uniform_real_distribution<float> act(-1.f, 1.f);
    TransitionSet d;
    d.hand = "myohand";
    d.state_dim = 21;
    d.action_dim = 39;
    for (int e = 0; e < 600; ++e) {
      std::vector<float> s(21), v(21), a(39), n(21);
      for (int k = 0; k < 21; ++k) s[k] = where(rng), v[k] = drift(rng);
      for (int t = 0; t < 8; ++t) {
        for (float& x : a) x = act(rng);
        for (int k = 0; k < 21; ++k) n[k] = s[k] + v[k];
        d.add(e, t, s.data(), a.data(), n.data());
        s = n;
      }
    }
    double error[2] = {0, 0}, still = 0;
    for (bool velocity : {false, true}) {
      learn::InHandTrainConfig cfg = quick(InHandMethod::kPddmMsl, 20);
      cfg.learning_rate = 1e-3;
      cfg.seed = seed;
      cfg.velocity_input = velocity;
      learn::InHandLearner l(InHandMethod::kPddmMsl, "reorient8", {64, 64}, nullptr, cfg);
      const learn::InHandTrainReport r = l.train(d);
      error[velocity] = r.validation_object_mae_m;
      still = r.static_object_mae_m;
      std::printf("seed %d, object error one step: %s %.3f mm (nothing moves %.3f mm)\n", static_cast<int>(seed),
                  velocity ? "velocity input" : "state only", 1000 * r.validation_object_mae_m,
                  1000 * r.static_object_mae_m);
    }
    ASSERT_GT(still, 0.0);
    EXPECT_LT(error[1], 0.6 * still) << "seed " << seed << ": the velocity input must show the drift";
    EXPECT_LT(error[1], 0.5 * error[0]) << "seed " << seed;
  }
}

// The loss's object weight: each dimension's squared error weighed as given (the object's
// position and axis by object_weight, the fingertips by 1); 1 is the paper's loss exactly.
TEST(InHandLearn, TheObjectWeightWeighsTheObjectsDimensionsInTheLoss) {
  learn::InHandTrainConfig cfg = quick(InHandMethod::kPddm, 1);
  learn::InHandLearner l(InHandMethod::kPddm, "reorient8", {16}, nullptr, cfg);
  l.train(randomData());
  torch::manual_seed(4);
  const torch::Tensor s0 = torch::randn({5, 21}), actions = torch::rand({5, 1, 39}) * 2 - 1,
                      target = torch::randn({5, 1, 21});
  {
    torch::NoGradGuard no_grad;
    l.net()->eval();
    const torch::Tensor sq = (l.net()->forward(s0, actions.select(1, 0)) - target.select(1, 0)).pow(2);
    torch::Tensor w = torch::ones({21});
    w.slice(0, 15, 21).fill_(5.0);
    const double plain = learn::inhandMultiStepLoss(l.net(), s0, actions, target, 0.95).item<double>();
    const double weighed = learn::inhandMultiStepLoss(l.net(), s0, actions, target, 0.95, {}, w).item<double>();
    EXPECT_NEAR(plain, sq.sum(1).mean().item<double>(), 1e-4 * plain);
    EXPECT_NEAR(weighed, (sq.slice(1, 0, 15).sum(1) + 5 * sq.slice(1, 15, 21).sum(1)).mean().item<double>(),
                1e-4 * weighed);
    EXPECT_GT(weighed, plain);
  }

  // training with it records it, a checkpoint keeps it, and a bad weight is refused
  cfg.object_weight = 5;
  learn::InHandLearner heavy(InHandMethod::kPddm, "reorient8", {16}, nullptr, cfg);
  heavy.train(randomData());
  EXPECT_EQ(heavy.info().training.value("object_weight", 0.0), 5.0);
  const fs::path ckpt = scratch("weighed.ckpt");
  heavy.save(ckpt.string());
  EXPECT_EQ(learn::InHandLearner::restore(ckpt.string()).config().object_weight, 5.0);
  for (double bad : {0.0, -1.0, static_cast<double>(NAN)}) {
    cfg.object_weight = bad;
    EXPECT_THROW(learn::InHandLearner(InHandMethod::kPddm, "reorient8", {16}, nullptr, cfg), Error) << bad;
  }
  // so is a thread count above 4 x the cores, naming the limit
  cfg.object_weight = 1;
  cfg.threads = maxThreadCount() + 1;
  try {
    cfg.validate();
    ADD_FAILURE() << "threads " << cfg.threads << " accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("[1, " + std::to_string(maxThreadCount()) + "]"), std::string::npos) << e.what();
  }
}

// `modex eval rotate-predict`: the XHAND scene explored from the ground truth in a richer
// object state, a model trained on it and its turn errors printed beside "nothing moves";
// a factorized method on a state its hand model was not made for is refused, naming why.
TEST(InHandLearn, RotatePredictTrainsOnARicherObjectStateAndRefusesOursOnIt) {
  const fs::path dir = fs::temp_directory_path() / ("modex_rotate_predict_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto run = [&](const std::string& options) {
    const fs::path out = dir / "out.txt";
    const int rc = std::system((std::string(MODEX_CLI) + " eval rotate-predict " + options + " > " + out.string() +
                                " 2>&1").c_str());
    std::ifstream in(out);
    return std::make_pair(rc, std::string((std::istreambuf_iterator<char>(in)), {}));
  };
  const auto [rc, text] = run("--object cube --state tilt --episodes 6 --test-episodes 3 --steps 20 --epochs 1");
  EXPECT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("state tilt (18 values"), std::string::npos) << text;
  EXPECT_NE(text.find("7 steps open loop"), std::string::npos) << text;
  const auto [ours_rc, ours_text] = run("--state full --method ours --hand-model none.modex");
  EXPECT_NE(ours_rc, 0);
  EXPECT_NE(ours_text.find("paper's state only"), std::string::npos) << ours_text;
  const auto [bad_rc, bad_text] = run("--state pose");
  EXPECT_NE(bad_rc, 0);
  EXPECT_NE(bad_text.find("paper, tilt, full"), std::string::npos) << bad_text;
  fs::remove_all(dir);
}
