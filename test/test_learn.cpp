// The internal model: the trainer learns known systems, its losses and sigma
// are what they claim, model files and bags survive round trips and damage,
// and a killed training resumes.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "modex/core/error.h"
#include "modex/core/explore.h"
#include "modex/core/threads.h"
#include "modex/learn/trainer.h"
#include "modex/ros/transition_bag.h"
#include <rosbag/bag.h>

using namespace modex;
using namespace modex::learn;
namespace fs = std::filesystem;

namespace {

fs::path tempDir() {
  const fs::path d = fs::temp_directory_path() / ("modex_learn_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

// s' = A s + B a on a 3-d state with 2 actions, in metres; episodes of 20 steps.
TransitionSet linearSystem(int episodes, std::uint64_t seed, bool noisy_second_action = false) {
  TransitionSet d;
  d.hand = "synthetic";
  d.setting = Setting::kSequential;
  d.state_dim = 3;
  d.action_dim = 2;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (int e = 0; e < episodes; ++e) {
    float s[3] = {0.02f * u(rng), 0.02f * u(rng), 0.02f * u(rng)};
    for (int t = 0; t < 20; ++t) {
      const float a[2] = {u(rng), u(rng)};
      const float b1 = noisy_second_action ? 0.f : 0.004f;  // unobservable second action
      const float s2[3] = {0.8f * s[0] + 0.01f * a[0], 0.8f * s[1] + b1 * a[1], 0.7f * s[2] + 0.005f * (a[0] - b1 * 100 * a[1] * 0.5f)};
      d.add(e, t, s, a, s2);
      std::copy(s2, s2 + 3, s);
    }
  }
  return d;
}

double variance(const std::vector<float>& v) {
  double m = 0, q = 0;
  for (float x : v) m += x;
  m /= v.size();
  for (float x : v) q += (x - m) * (x - m);
  return q / v.size();
}

}  // namespace

TEST(Trainer, LearnsALinearSystemToOnePercentOfItsVariance) {
  const TransitionSet data = linearSystem(200, 1);
  TrainConfig cfg;
  cfg.hidden = {64, 64};
  cfg.epochs = 40;
  cfg.learning_rate = 1e-3;
  cfg.horizon = 1;
  const TrainResult r = train(data, cfg);
  const double mse = r.info.training["validation_mse_m2"].get<double>();
  // stated target: held-out one-step MSE below 1 % of the next state's variance
  EXPECT_LT(mse, 0.01 * variance(data.next_states)) << "mse " << mse;
  EXPECT_LT(r.history.back().validation_loss, 0.1 * r.history.front().validation_loss);
}

TEST(Trainer, MultiStepLossEqualsAHandComputedValue) {
  // f(s, a) = s + a exactly: one linear layer with weights [1, 1] and no bias.
  Mlp net(2, std::vector<int>{}, 1);
  {
    torch::NoGradGuard g;
    auto p = net->parameters();
    p[0].copy_(torch::tensor({{1.0f, 1.0f}}));
    p[1].zero_();
  }
  const torch::Tensor s0 = torch::zeros({1, 1});
  const torch::Tensor actions = torch::tensor({1.0f, 2.0f}).reshape({1, 2, 1});
  const torch::Tensor targets = torch::tensor({0.5f, 2.0f}).reshape({1, 2, 1});
  // rollout: s1 = 1 (target 0.5, err^2 0.25); s2 = 3 (target 2, err^2 1)
  // loss = (1 * 0.25 + 0.5 * 1) / (1 + 0.5) = 0.5
  EXPECT_NEAR(multiStepLoss(net, s0, actions, targets, 0.5).item<double>(), 0.5, 1e-6);
  // horizon 1 is the plain squared error
  EXPECT_NEAR(multiStepLoss(net, s0, actions.slice(1, 0, 1), targets.slice(1, 0, 1), 0.5).item<double>(), 0.25, 1e-6);
}

// multiStepLoss computes the first layer's action part for all steps at once and reduces all
// steps together (fewer operations); it must stay the plain rollout's loss, with its gradients.
TEST(Trainer, MultiStepLossAndItsGradientsAreThePlainRollouts) {
  torch::manual_seed(3);
  struct Case {
    std::vector<int> hidden;
    int horizon;
    bool freeze_first;  // the first layer frozen: only the others get gradients
  };
  for (const Case& c : {Case{{}, 4, false}, Case{{32}, 4, false}, Case{{32, 16, 8}, 4, false}, Case{{32}, 1, false},
                        Case{{32, 16}, 3, true}}) {
    const auto& hidden = c.hidden;
    Mlp net(5 + 3, hidden, 5);
    if (c.freeze_first) {
      for (auto& p : net->layers[0]->parameters()) p.set_requires_grad(false);
    }
    const int h = c.horizon;
    const torch::Tensor s0 = torch::randn({7, 5}), actions = torch::rand({7, h, 3}) * 2 - 1,
                        targets = torch::randn({7, h, 5});
    // the plain rollout, as the paper writes the loss
    torch::Tensor s = s0, total = torch::zeros({});
    double weights = 0, w = 1;
    for (int t = 0; t < h; ++t) {
      s = net->forward(torch::cat({s, actions.select(1, t)}, 1));
      total = total + w * (s - targets.select(1, t)).pow(2).sum(1).mean();
      weights += w;
      w *= 0.9;
    }
    const torch::Tensor plain = total / weights;
    net->zero_grad();
    plain.backward();
    std::vector<torch::Tensor> plain_grads;
    for (const auto& p : net->parameters()) plain_grads.push_back(p.requires_grad() ? p.grad().clone() : torch::Tensor());
    net->zero_grad();
    const torch::Tensor fast = multiStepLoss(net, s0, actions, targets, 0.9);
    fast.backward();
    EXPECT_NEAR(fast.item<double>(), plain.item<double>(), 1e-5 * plain.item<double>()) << hidden.size();
    const auto params = net->parameters();
    for (size_t i = 0; i < params.size(); ++i) {
      if (!params[i].requires_grad()) {
        EXPECT_FALSE(params[i].grad().defined()) << "a frozen parameter got a gradient";
        continue;
      }
      EXPECT_TRUE(torch::allclose(params[i].grad(), plain_grads[i], 1e-4, 1e-6))
          << hidden.size() << " layers, horizon " << h << ", parameter " << i;
    }
  }
}

TEST(Trainer, InverseModelSigmaIsTheHeldOutMeanAbsoluteError) {
  // the second action leaves no trace in the state: the best L1 guess is its
  // median 0, so sigma for it is E|U(-1, 1)| = 0.5; the first is recoverable.
  const TransitionSet data = linearSystem(300, 2, /*noisy_second_action=*/true);
  TrainConfig cfg;
  cfg.kind = ModelKind::kInverse;
  cfg.hidden = {64, 64};
  cfg.epochs = 40;
  cfg.learning_rate = 1e-3;
  const TrainResult r = train(data, cfg);
  ASSERT_EQ(r.info.sigma.size(), 2u);
  EXPECT_LT(r.info.sigma[0], 0.15);
  EXPECT_NEAR(r.info.sigma[1], 0.5, 0.06);
}

TEST(Trainer, ResumingAfterAnInterruptionGivesTheSameModel) {
  const TransitionSet data = linearSystem(60, 3);
  const fs::path dir = tempDir();
  TrainConfig cfg;
  cfg.hidden = {32};
  cfg.epochs = 6;
  cfg.learning_rate = 1e-3;
  cfg.early_stop_patience = 100;
  const TrainResult straight = train(data, cfg);

  cfg.checkpoint_path = (dir / "resume.checkpoint").string();
  train(data, cfg, {}, [](const EpochReport& r) { return r.epoch < 3; });  // "killed" after epoch 3
  ASSERT_TRUE(fs::exists(cfg.checkpoint_path));
  const TrainResult resumed = train(data, cfg);
  for (size_t i = 0; i < resumed.history.size(); ++i) {
    EXPECT_NEAR(resumed.history[i].validation_loss, straight.history[i].validation_loss, 1e-6) << "epoch " << i + 1;
  }
  EXPECT_EQ(resumed.resumed_from_epoch, 3);
  EXPECT_EQ(resumed.epochs_run, 6);
  auto a = straight.net->parameters(), b = resumed.net->parameters();
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::allclose(a[i], b[i], 1e-5, 1e-6)) << "parameter " << i;
}

// Two threads split each batch (the trainer's data-parallel step): the same
// statistics as one thread, so the same training up to float rounding, for the
// multi-step forward loss and the inverse L1 loss; a resume may change the threads.
TEST(Trainer, TwoThreadsTrainTheSameModelAsOne) {
  const TransitionSet data = linearSystem(60, 4);
  for (const ModelKind kind : {ModelKind::kForward, ModelKind::kInverse}) {
    TrainConfig cfg;
    cfg.kind = kind;
    cfg.hidden = {32, 32};
    cfg.epochs = 4;
    cfg.horizon = 5;
    cfg.batch_size = 37;  // shares of 19 and 18, the last batch smaller
    cfg.learning_rate = 1e-3;
    cfg.early_stop_patience = 100;
    const TrainResult one = train(data, cfg);
    cfg.threads = 2;
    const TrainResult two = train(data, cfg);
    ASSERT_EQ(one.history.size(), two.history.size());
    for (size_t i = 0; i < one.history.size(); ++i) {
      EXPECT_NEAR(two.history[i].train_loss, one.history[i].train_loss, 1e-4 * one.history[i].train_loss) << i;
      EXPECT_NEAR(two.history[i].validation_loss, one.history[i].validation_loss, 1e-4 * one.history[i].validation_loss)
          << i;
    }
    EXPECT_LT(one.history.back().validation_loss, one.history.front().validation_loss) << "it trains";
    auto a = one.net->parameters(), b = two.net->parameters();
    for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::allclose(a[i], b[i], 1e-3, 1e-5)) << "parameter " << i;
  }
  // a checkpoint written at one thread resumes at two
  const fs::path dir = tempDir();
  TrainConfig cfg;
  cfg.hidden = {32};
  cfg.epochs = 4;
  cfg.learning_rate = 1e-3;
  cfg.early_stop_patience = 100;
  cfg.checkpoint_path = (dir / "threads.checkpoint").string();
  train(data, cfg, {}, [](const EpochReport& r) { return r.epoch < 2; });
  cfg.threads = 2;
  const TrainResult resumed = train(data, cfg);
  EXPECT_EQ(resumed.resumed_from_epoch, 2);
  EXPECT_EQ(resumed.epochs_run, 4);
}

TEST(Trainer, TheEtaIsTheRemainingEpochsAtTheRateSoFar) {
  // A user plans around the ETA: at epoch k of E it is elapsed / k x (E - k), never elapsed x (E - k).
  const TransitionSet data = linearSystem(60, 4);
  TrainConfig cfg;
  cfg.hidden = {32};
  cfg.epochs = 5;
  cfg.early_stop_patience = 100;
  std::vector<EpochReport> reports;
  train(data, cfg, {}, [&](const EpochReport& r) {
    reports.push_back(r);
    return true;
  });
  ASSERT_EQ(reports.size(), 5u);
  for (const EpochReport& r : reports) {
    EXPECT_NEAR(r.eta_s, r.elapsed_s / r.epoch * (cfg.epochs - r.epoch), 1e-9) << "epoch " << r.epoch;
  }
  EXPECT_EQ(reports.back().eta_s, 0.0);
}

TEST(Trainer, BadDataAndConfigurationAreRefused) {
  TransitionSet data = linearSystem(20, 4);
  data.next_states[37] = std::nanf("");
  TrainConfig cfg;
  cfg.epochs = 1;
  try {
    train(data, cfg);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("next_state of transition 12"), std::string::npos) << e.what();
  }
  EXPECT_THROW(train(TransitionSet(), cfg), Error);
  cfg.hidden = {};
  EXPECT_THROW(train(linearSystem(20, 4), cfg), Error);
  cfg.hidden = {8};
  cfg.learning_rate = -1;
  EXPECT_THROW(train(linearSystem(20, 4), cfg), Error);
  cfg.learning_rate = 1e-3;
  // a thread count <= 0 or above 4 x the cores is refused, naming the limit
  for (int threads : {0, -2, maxThreadCount() + 1}) {
    cfg.threads = threads;
    try {
      train(linearSystem(20, 4), cfg);
      ADD_FAILURE() << "threads " << threads << " accepted";
    } catch (const Error& e) {
      const std::string limit = "[1, " + std::to_string(maxThreadCount()) + "] (4 x this machine's";
      EXPECT_NE(std::string(e.what()).find("threads must be a whole number in " + limit), std::string::npos) << e.what();
    }
  }
  cfg.threads = maxThreadCount();
  EXPECT_NO_THROW(cfg.validate());
}

// ---------------------------------------------------------------- model files

TEST(ModelFile, RoundTripKeepsPredictionsAndDescription) {
  const fs::path dir = tempDir();
  const TransitionSet data = linearSystem(30, 5);
  TrainConfig cfg;
  cfg.hidden = {16, 16};
  cfg.epochs = 2;
  TrainResult r = train(data, cfg, {{"bags", {"x.bag"}}});
  const std::string path = (dir / "m.modex").string();
  saveModel(path, r.info, r.net);
  for (const auto& f : fs::directory_iterator(dir)) EXPECT_EQ(f.path().filename().string().find(".tmp"), std::string::npos);
  InternalModel m = loadModel(path);
  EXPECT_EQ(m.info().hand, "synthetic");
  EXPECT_EQ(m.info().hidden, (std::vector<int>{16, 16}));
  EXPECT_EQ(m.info().state_mean, r.info.state_mean);
  EXPECT_EQ(m.info().provenance["bags"][0], "x.bag");
  EXPECT_EQ(m.info().training["epochs_run"], 2);
  const torch::Tensor s = torch::rand({5, 3}) * 0.02, a = torch::rand({5, 2}) * 2 - 1;
  r.net->eval();
  const torch::Tensor direct =
      r.net->forward(torch::cat({(s - torch::tensor(r.info.state_mean)) / torch::tensor(r.info.state_std), a}, 1)) *
          torch::tensor(r.info.state_std) + torch::tensor(r.info.state_mean);
  EXPECT_TRUE(torch::allclose(m.predictNext(s, a), direct));
}

TEST(ModelFile, DamagedFilesAreClearErrors) {
  const fs::path dir = tempDir();
  TrainConfig cfg;
  cfg.hidden = {8};
  cfg.epochs = 1;
  TrainResult r = train(linearSystem(20, 6), cfg);
  const std::string path = (dir / "ok.modex").string();
  saveModel(path, r.info, r.net);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  auto write = [&](const std::string& name, const std::string& content) {
    const std::string p = (dir / name).string();
    std::ofstream(p, std::ios::binary) << content;
    return p;
  };
  auto expectError = [](const std::string& p, const std::string& words) {
    try {
      loadModel(p);
      ADD_FAILURE() << p << " loaded";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  expectError(write("cut.modex", bytes.substr(0, bytes.size() / 2)), "truncated");
  std::string flipped = bytes;
  flipped[bytes.size() - 40] ^= 0x5A;
  expectError(write("flip.modex", flipped), "corrupt");
  std::string v2 = bytes;
  v2[8] = 2;
  expectError(write("v2.modex", v2), "version 2");
  expectError(write("junk.modex", "hello"), "not a MoDex model file");
  expectError((dir / "missing.modex").string(), "missing");
  EXPECT_THROW(saveModel((dir / "no" / "such" / "dir.modex").string(), r.info, r.net), Error);
  // a model for another hand or of another kind is refused by name
  InternalModel m = loadModel(path);
  const HandDescription allegro = loadHand("allegro");
  try {
    m.checkFor(allegro, ModelKind::kForward, path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("hand 'synthetic', not 'allegro'"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------- bags

TEST(TransitionBag, RoundTripAndExplorationDeterminism) {
  const fs::path dir = tempDir();
  ExploreConfig c;
  c.setting = Setting::kSequential;
  c.transitions = 300;
  c.seed = 9;
  const auto model = SimModel::load(loadHand("robotiq"));
  const TransitionSet one_thread = [&] { auto x = c; x.threads = 1; return explore(model, x); }();
  const TransitionSet data = explore(model, c);  // two threads: the same data
  EXPECT_EQ(one_thread.states, data.states);
  EXPECT_EQ(one_thread.actions, data.actions);
  ASSERT_EQ(data.size(), 300u);
  EXPECT_EQ(data.episodes[299], 5);
  EXPECT_EQ(data.steps[299], 49);
  // sequential: each next state is the following step's state
  for (size_t i = 0; i + 1 < data.size(); ++i) {
    if (data.episodes[i] != data.episodes[i + 1]) continue;
    for (int k = 0; k < data.state_dim; ++k) EXPECT_EQ(data.next_states[i * 9 + k], data.states[(i + 1) * 9 + k]);
  }
  const std::string path = (dir / "robotiq.bag").string();
  ros_bridge::writeTransitionBag(path, data);
  const TransitionSet back = ros_bridge::readTransitionBags({path});
  EXPECT_EQ(back.hand, "robotiq");
  EXPECT_EQ(back.setting, Setting::kSequential);
  EXPECT_EQ(back.states, data.states);
  EXPECT_EQ(back.actions, data.actions);
  EXPECT_EQ(back.next_states, data.next_states);
  EXPECT_EQ(back.episodes, data.episodes);
  EXPECT_EQ(back.steps, data.steps);
  // two bags: episodes stay apart
  const TransitionSet two = ros_bridge::readTransitionBags({path, path});
  EXPECT_EQ(two.size(), 600u);
  EXPECT_EQ(two.episodes[300], 6);
}

TEST(TransitionBag, MismatchedAndEmptyBagsAreNamed) {
  const fs::path dir = tempDir();
  ExploreConfig c;
  c.transitions = 100;
  const std::string robotiq = (dir / "r.bag").string(), allegro = (dir / "a.bag").string(),
                    qs = (dir / "q.bag").string(), empty = (dir / "e.bag").string();
  ros_bridge::writeTransitionBag(robotiq, explore(SimModel::load(loadHand("robotiq")), c));
  ros_bridge::writeTransitionBag(allegro, explore(SimModel::load(loadHand("allegro")), c));
  c.setting = Setting::kQuasiStatic;
  c.transitions = 20;
  ros_bridge::writeTransitionBag(qs, explore(SimModel::load(loadHand("robotiq")), c));
  { rosbag::Bag b(empty, rosbag::bagmode::Write); }
  auto expectError = [](const std::vector<std::string>& bags, const std::string& words) {
    try {
      ros_bridge::readTransitionBags(bags);
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  expectError({robotiq, allegro}, "hand 'allegro'");
  expectError({robotiq, qs}, "cannot mix it with sequential");
  expectError({empty}, "no modex/Transition");
  expectError({(dir / "nope.bag").string()}, "nope.bag");
  expectError({}, "no bag");
}

TEST(TransitionBag, TruncatedAndCorruptBagsAreErrorsAndTheValidPrefixRecovers) {
  const fs::path dir = tempDir();
  ExploreConfig c;
  c.transitions = 2000;
  const TransitionSet data = explore(SimModel::load(loadHand("allegro")), c);
  const std::string path = (dir / "full.bag").string();
  ros_bridge::writeTransitionBag(path, data);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});

  const std::string cut = (dir / "cut.bag").string();
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() * 6 / 10);
  try {
    ros_bridge::readTransitionBags({cut});
    FAIL() << "a truncated bag was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cut.bag"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--recover"), std::string::npos) << e.what();
  }
  std::vector<ros_bridge::BagReadReport> reports;
  const TransitionSet prefix = ros_bridge::readTransitionBags({cut}, true, &reports);
  EXPECT_TRUE(reports[0].recovered);
  EXPECT_GT(prefix.size(), 1000u);
  EXPECT_LT(prefix.size(), 2000u);
  // the prefix is exactly the first transitions
  EXPECT_TRUE(std::equal(prefix.states.begin(), prefix.states.end(), data.states.begin()));
  EXPECT_TRUE(std::equal(prefix.actions.begin(), prefix.actions.end(), data.actions.begin()));

  std::string garbled = bytes;
  for (size_t i = 0; i < 64; ++i) garbled[13 + i] = static_cast<char>(0xFF);  // the bag header record
  const std::string bad = (dir / "bad.bag").string();
  std::ofstream(bad, std::ios::binary) << garbled;
  EXPECT_THROW(ros_bridge::readTransitionBags({bad}), Error);
  std::ofstream((dir / "text.bag").string()) << "not a bag at all";
  EXPECT_THROW(ros_bridge::readTransitionBags({(dir / "text.bag").string()}, true), Error);
}

// ---------------------------------------------------------------- a real kill

TEST(TrainCommand, ASigkilledTrainingResumesFromItsCheckpoint) {
  const fs::path dir = tempDir();
  const std::string bag = (dir / "kill.bag").string(), out = (dir / "kill.modex").string();
  ExploreConfig c;
  c.transitions = 3000;
  ros_bridge::writeTransitionBag(bag, explore(SimModel::load(loadHand("allegro")), c));
  const std::string args = std::string(MODEX_CLI) + " train --bags " + bag + " --out " + out +
                           " --hidden 64,64 --epochs 40 --patience 100 --horizon 3";
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    const std::string cmd = args + " > " + (dir / "first.log").string() + " 2>&1";
    execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), nullptr);
    _exit(127);
  }
  const std::string checkpoint = out + ".checkpoint";
  for (int i = 0; i < 600 && !fs::exists(checkpoint); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE(fs::exists(checkpoint)) << "no checkpoint appeared";
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the training finished before it could be killed";
  EXPECT_FALSE(fs::exists(out)) << "a killed training must not leave a model";
  EXPECT_EQ(std::system((args + " > " + (dir / "second.log").string() + " 2>&1").c_str()), 0);
  std::ifstream log(dir / "second.log");
  const std::string text((std::istreambuf_iterator<char>(log)), {});
  EXPECT_NE(text.find("resumed from the checkpoint after epoch"), std::string::npos) << text;
  EXPECT_EQ(loadModel(out).info().training["epochs_run"], 40);
  EXPECT_FALSE(fs::exists(checkpoint)) << "the checkpoint is removed once the model is written";
}

TEST(ModelFile, RefusesAModelOfAnOlderVersionOfTheHand) {
  HandDescription hand = loadHand("allegro");
  learn::ModelInfo info;
  info.kind = learn::ModelKind::kForward;
  info.hand = "allegro";
  info.setting = Setting::kQuasiStatic;
  info.state_dim = hand.state_dim;
  info.action_dim = hand.action_dim;
  info.hidden = {8};
  info.state_mean.assign(hand.state_dim, 0.0f);
  info.state_std.assign(hand.state_dim, 1.0f);
  learn::Mlp net(info.inputs(), info.hidden, info.outputs());
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("modex_digest_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "f.modex").string();
  learn::saveModel(path, info, net);
  const learn::InternalModel model = learn::loadModel(path);
  ASSERT_TRUE(model.info().provenance.contains("hand_model_crc32"));
  EXPECT_NO_THROW(model.checkFor(hand, learn::ModelKind::kForward, "the model"));
  // the same hand after its MJCF changed (as when a model generator is fixed)
  const std::string changed = (dir / "allegro.xml").string();
  std::filesystem::copy_file(hand.mjcf_path, changed);
  std::ofstream(changed, std::ios::app) << "<!-- a changed joint -->\n";
  hand.mjcf_path = changed;
  try {
    model.checkFor(hand, learn::ModelKind::kForward, "the model");
    ADD_FAILURE() << "a model of another version of the hand was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("train it again"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}
