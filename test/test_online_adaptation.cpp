// Online adaptation (issue 16, item 3): the residual detector on a real hand
// (quiet on 1,000 healthy steps, fires on a fault), fine-tuning in the background
// that recovers a synthetic linear system with one input zeroed, a fine-tune that
// would make the model worse is not offered, the swap happens only when the
// control loop takes it, and bad input is refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <sstream>
#include <random>

#include "modex/core/error.h"
#include "modex/learn/trainer.h"
#include "modex/plan/adaptation_study.h"
#include "modex/plan/online_adaptation.h"
#include "modex/plan/online_study.h"
#include "small_models.h"
#include "test_seed.h"

using namespace modex;
namespace fs = std::filesystem;

namespace {

torch::Tensor rowOf(const std::vector<float>& v, size_t i, int dim) {
  return torch::tensor(std::vector<float>(v.begin() + i * dim, v.begin() + (i + 1) * dim));
}

// Feeds transitions [from, to) of `data` to the adapter as one episode each (quasi-static).
std::vector<plan::AdaptationStep> feed(plan::OnlineAdapter& a, const TransitionSet& data, size_t from, size_t to,
                                       int* episode) {
  std::vector<plan::AdaptationStep> out;
  for (size_t i = from; i < to; ++i) {
    out.push_back(a.record(rowOf(data.states, i, data.state_dim), rowOf(data.actions, i, data.action_dim),
                           rowOf(data.next_states, i, data.state_dim), (*episode)++));
  }
  return out;
}

// A made-up hand whose fingertips move linearly with the action: s' = s + B a.
struct LinearHand {
  HandDescription hand;
  Eigen::MatrixXf B;
  explicit LinearHand(std::uint64_t seed) {
    hand.name = "linear";
    hand.state_dim = 6;
    hand.action_dim = 3;
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> n(0, 0.01f);
    B = Eigen::MatrixXf(6, 3);
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 3; ++j) B(i, j) = n(rng);
  }
  TransitionSet sample(int count, std::uint64_t seed) const {
    TransitionSet d;
    d.hand = hand.name;
    d.setting = Setting::kQuasiStatic;
    d.state_dim = 6;
    d.action_dim = 3;
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> us(-0.05f, 0.05f), ua(-1, 1);
    for (int k = 0; k < count; ++k) {
      Eigen::VectorXf s(6), a(3);
      for (int i = 0; i < 6; ++i) s[i] = us(rng);
      for (int j = 0; j < 3; ++j) a[j] = ua(rng);
      const Eigen::VectorXf n = s + B * a;
      d.add(k, 0, s.data(), a.data(), n.data());
    }
    return d;
  }
};

std::shared_ptr<learn::InternalModel> trainForward(const TransitionSet& data, const std::vector<int>& hidden,
                                                   int epochs) {
  learn::TrainConfig tc = learn::defaultTrainConfig(learn::ModelKind::kForward, Setting::kQuasiStatic);
  tc.hidden = hidden;
  tc.epochs = epochs;
  tc.learning_rate = 1e-3;
  tc.seed = modex::testing::seedOffset();
  const learn::TrainResult r = learn::train(data, tc);
  return std::make_shared<learn::InternalModel>(r.info, r.net);
}

double rmsMm(learn::InternalModel& m, const TransitionSet& d) { return 1000 * std::sqrt(learn::evaluate(m, d).mse_m2); }

}  // namespace

// The detector on the Allegro: its threshold learned from 200 healthy steps, then
// silent for 1,000 more healthy ones; fatigue 0.4 on every actuator and one broken
// finger actuator are each declared within a few windows.
TEST(OnlineAdaptation, DetectorIsQuietOnHealthyStepsAndFiresOnAFault) {
  const modex::testing::SmallAllegroModels small = modex::testing::trainSmallAllegroModels();
  const HandDescription& hand = small.hand;
  ExploreConfig ec;
  ec.setting = Setting::kQuasiStatic;
  ec.transitions = 1200;
  ec.seed = 7 + modex::testing::seedOffset();
  const TransitionSet healthy = explore(small.models.simulator, ec);

  plan::OnlineAdaptationConfig cfg;  // the node's defaults
  for (const auto& scenario : plan::adaptationScenarios(hand, {hand.actuators[5]}, {0.4}, {})) {
    plan::OnlineAdapter adapter(hand, Setting::kQuasiStatic, small.models, cfg);
    int episode = 0;
    auto steps = feed(adapter, healthy, 0, 200, &episode);
    ASSERT_EQ(adapter.phase(), plan::AdaptationPhase::kHealthy) << "calibrated after 200 steps";
    const double threshold = adapter.detector().threshold_m();
    steps = feed(adapter, healthy, 200, 1200, &episode);
    double largest = 0;
    for (const auto& s : steps) {
      EXPECT_FALSE(s.fault_declared) << "a fault declared on healthy step " << s.step;
      largest = std::max(largest, s.smoothed_m);
    }
    std::printf("healthy: threshold %.2f mm, largest smoothed residual on 1,000 steps %.2f mm (%.0f %%)\n",
                1000 * threshold, 1000 * largest, 100 * largest / threshold);

    plan::AdaptationConfig ac;
    ac.setting = Setting::kQuasiStatic;
    const TransitionSet faulty = plan::exploreWithFault(small.models.simulator, scenario, ac, 200, 11);
    steps = feed(adapter, faulty, 0, 200, &episode);
    int declared_at = -1;
    for (size_t i = 0; i < steps.size(); ++i) {
      if (steps[i].fault_declared && declared_at < 0) declared_at = static_cast<int>(i) + 1;
    }
    std::vector<double> faulty_smoothed;
    for (const auto& st : steps) faulty_smoothed.push_back(st.smoothed_m);
    std::sort(faulty_smoothed.begin(), faulty_smoothed.end());
    std::printf("%s: declared after %d faulty steps (window %d); smoothed residual under the fault: median %.0f %% of "
                "the threshold\n",
                scenario.name.c_str(), declared_at, cfg.window, 100 * faulty_smoothed[100] / threshold);
    EXPECT_GT(declared_at, 0) << scenario.name << ": never declared";
    EXPECT_LE(declared_at, 5 * cfg.window) << scenario.name;
    EXPECT_EQ(adapter.phase(), plan::AdaptationPhase::kFault);
    EXPECT_GE(steps.back().buffered, 200 - declared_at) << "the fault's transitions are kept";
    adapter.waitForFineTune();
  }
}

// s' = s + B a, and one input breaks (B's column zeroed): the adapter declares the
// fault, fine-tunes in the background on what it sees, and the model it offers
// predicts the broken system within 1.5 mm RMS (the unchanged model: several mm).
TEST(OnlineAdaptation, FineTuningRecoversALinearSystemWithOneInputZeroed) {
  LinearHand healthy(3 + modex::testing::seedOffset());
  auto model = trainForward(healthy.sample(3000, 1), {64, 64}, 60);
  LinearHand broken = healthy;
  broken.B.col(1).setZero();
  const TransitionSet check = broken.sample(500, 99);
  const double unchanged_mm = rmsMm(*model, check);
  const double healthy_mm = rmsMm(*model, healthy.sample(500, 98));

  plan::OnlineAdaptationConfig cfg;
  cfg.calibration_steps = 100;
  cfg.min_samples = 400;
  cfg.refit_every = 400;
  cfg.refine_until = 800;
  cfg.epochs = 40;
  cfg.learning_rate = 1e-3;
  cfg.output_dir = (fs::temp_directory_path() / ("modex_online_" + std::to_string(::getpid()))).string();
  plan::ModelSet models;
  models.forward = model;
  plan::OnlineAdapter adapter(healthy.hand, Setting::kQuasiStatic, models, cfg);
  int episode = 0;
  feed(adapter, healthy.sample(100, 2), 0, 100, &episode);
  const TransitionSet stream = broken.sample(2000, 5);
  size_t i = 0;
  while (i < stream.size() && !adapter.fineTuning() && adapter.phase() != plan::AdaptationPhase::kFault) {
    feed(adapter, stream, i, i + 1, &episode), ++i;
  }
  ASSERT_EQ(adapter.phase(), plan::AdaptationPhase::kFault) << "the broken input was not noticed in " << i << " steps";
  while (i < stream.size() && !adapter.fineTuning()) feed(adapter, stream, i, i + 1, &episode), ++i;
  ASSERT_TRUE(adapter.fineTuning()) << "no fine-tune started";
  adapter.waitForFineTune();
  EXPECT_EQ(adapter.models().forward, model) << "nothing is swapped before the control loop takes it";
  auto outcome = adapter.takeOutcome();
  ASSERT_TRUE(outcome.has_value());
  ASSERT_TRUE(outcome->accepted) << outcome->message;
  EXPECT_NE(adapter.models().forward, model);
  EXPECT_FALSE(adapter.takeOutcome().has_value()) << "an outcome is taken once";
  const double adapted_mm = rmsMm(*adapter.models().forward, check);
  std::printf("linear system: healthy %.2f mm, one input zeroed %.2f mm, adapted %.2f mm (%s)\n", healthy_mm,
              unchanged_mm, adapted_mm, outcome->message.c_str());
  EXPECT_GT(unchanged_mm, 3.0);
  EXPECT_LT(adapted_mm, 1.5);
  EXPECT_LT(outcome->forward_after_mm, outcome->forward_before_mm);
  EXPECT_EQ(outcome->samples + outcome->held_out, 400);

  // the file it wrote describes itself: fine-tuned from the original, when, on what
  ASSERT_EQ(outcome->files.size(), 1u);
  const learn::InternalModel written = learn::loadModel(outcome->files[0]);
  const auto& p = written.info().provenance;
  ASSERT_TRUE(p.contains("online_adaptation")) << p.dump();
  EXPECT_EQ(p["online_adaptation"]["samples"].get<long>(), outcome->samples);
  EXPECT_GT(p["online_adaptation"]["fault_declared_at_step"].get<long>(), 100);
  EXPECT_TRUE(p.contains("fine_tuned_from"));

  // with the adapted model the residual falls below the threshold again: recovered
  bool recovered = false;
  for (size_t k = 0; k < 100 && i < stream.size(); ++k, ++i) {
    recovered |= feed(adapter, stream, i, i + 1, &episode).back().recovered;
  }
  EXPECT_TRUE(recovered);
  EXPECT_EQ(adapter.phase(), plan::AdaptationPhase::kRecovered);

  // recovered on 400 transitions, it goes on refining on more of the fault, up to refine_until (800)
  while (i < stream.size() && !adapter.fineTuning()) feed(adapter, stream, i, i + 1, &episode), ++i;
  ASSERT_TRUE(adapter.fineTuning()) << "no refinement after the recovery";
  adapter.waitForFineTune();
  const auto refined = adapter.takeOutcome();
  ASSERT_TRUE(refined.has_value());
  EXPECT_EQ(refined->samples + refined->held_out, 800);
  EXPECT_EQ(adapter.phase(), plan::AdaptationPhase::kRecovered);
  bool more = false;
  for (size_t k = 0; k < 500 && i < stream.size(); ++k, ++i) {
    feed(adapter, stream, i, i + 1, &episode);
    more |= adapter.fineTuning();
  }
  EXPECT_FALSE(more) << "a fine-tune after the buffer reached refine_until";
  EXPECT_EQ(adapter.phase(), plan::AdaptationPhase::kRecovered);
  fs::remove_all(cfg.output_dir);
}

// A fine-tune that would predict the held-out transitions worse (here: a learning
// rate that wrecks the network) is not offered, and the models stay.
TEST(OnlineAdaptation, AFineTuneThatMakesTheModelWorseIsNotSwappedIn) {
  LinearHand healthy(4);
  auto model = trainForward(healthy.sample(2000, 1), {64, 64}, 40);
  LinearHand broken = healthy;
  broken.B.col(0).setZero();
  plan::OnlineAdaptationConfig cfg;
  cfg.calibration_steps = 100;
  cfg.min_samples = 200;
  cfg.learning_rate = 0.9;
  cfg.epochs = 5;
  plan::ModelSet models;
  models.forward = model;
  plan::OnlineAdapter adapter(healthy.hand, Setting::kQuasiStatic, models, cfg);
  int episode = 0;
  feed(adapter, healthy.sample(100, 2), 0, 100, &episode);
  const TransitionSet stream = broken.sample(400, 5);
  size_t i = 0;
  while (i < stream.size() && !adapter.fineTuning()) feed(adapter, stream, i, i + 1, &episode), ++i;
  ASSERT_TRUE(adapter.fineTuning());
  // the control loop goes on while the fine-tune runs: record() does not wait for it
  const long before = feed(adapter, stream, i, i + 1, &episode).back().step;
  EXPECT_EQ(before, 100 + static_cast<long>(i) + 1);
  adapter.waitForFineTune();
  auto outcome = adapter.takeOutcome();
  ASSERT_TRUE(outcome.has_value());
  EXPECT_FALSE(outcome->accepted) << outcome->message;
  EXPECT_EQ(adapter.models().forward, model) << "the model in use must stay";
  std::printf("refused: %s\n", outcome->message.c_str());
}

TEST(OnlineAdaptation, BadInputIsRefusedNamingIt) {
  LinearHand h(5);
  plan::ModelSet models;
  models.forward = trainForward(h.sample(300, 1), {16}, 2);
  plan::OnlineAdaptationConfig cfg;
  plan::OnlineAdapter adapter(h.hand, Setting::kQuasiStatic, models, cfg);
  const torch::Tensor s = torch::zeros({6}), a = torch::zeros({3});
  auto message = [&](const torch::Tensor& st, const torch::Tensor& ac, const torch::Tensor& nx) {
    try {
      adapter.record(st, ac, nx, 0);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message(torch::zeros({5}), a, s).find("the state has 5 values (expected 6)"), std::string::npos);
  EXPECT_NE(message(s, torch::zeros({4}), s).find("the action has 4 values"), std::string::npos);
  torch::Tensor nan = s.clone();
  nan[2] = NAN;
  EXPECT_NE(message(s, a, nan).find("the next state[2] is not finite"), std::string::npos);
  EXPECT_EQ(adapter.record(s, a, s, 0).step, 1) << "refused steps are not counted";

  auto refused = [&](auto change, const std::string& field) {
    plan::OnlineAdaptationConfig c;
    change(c);
    try {
      plan::OnlineAdapter x(h.hand, Setting::kQuasiStatic, models, c);
      ADD_FAILURE() << field << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  refused([](auto& c) { c.window = 0; }, "window");
  refused([](auto& c) { c.threshold_m = NAN; }, "threshold_m");
  refused([](auto& c) { c.threshold_factor = 0.5; }, "threshold_factor");
  refused([](auto& c) { c.learning_rate = 0; }, "learning_rate");
  refused([](auto& c) { c.buffer_capacity = 10; }, "buffer_capacity");
  try {
    plan::OnlineAdapter x(h.hand, Setting::kSequential, models, cfg);
    ADD_FAILURE() << "a quasi-static model accepted for the sequential setting";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("quasi_static"), std::string::npos) << e.what();
  }
  HandDescription other = h.hand;
  other.name = "shadow";
  EXPECT_THROW(plan::OnlineAdapter(other, Setting::kQuasiStatic, models, cfg), Error);
  // fine-tuning data of another setting (another step length) are refused, naming both
  TransitionSet sequential = h.sample(100, 3);
  sequential.setting = Setting::kSequential;
  try {
    learn::fineTune(*models.forward, sequential, learn::defaultTrainConfig(learn::ModelKind::kForward, Setting::kQuasiStatic));
    ADD_FAILURE() << "sequential data accepted to fine-tune a quasi-static model";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sequential transitions; the model was trained on quasi_static"),
              std::string::npos) << e.what();
  }
}

// The planner takes other models between steps, and refuses ones that do not fit,
// keeping what it had.
TEST(OnlineAdaptation, PlannerReplacesItsModelsOnlyWithOnesThatFit) {
  const modex::testing::SmallAllegroModels small = modex::testing::trainSmallAllegroModels();
  plan::PlannerConfig pc = plan::PlannerConfig::defaults(Setting::kQuasiStatic, "allegro");
  pc.samples = 64;
  plan::ReachPlanner planner(small.hand, Setting::kQuasiStatic, plan::Method::kModex, pc, small.models);
  plan::ModelSet no_inverse = small.models;
  no_inverse.inverse = nullptr;
  EXPECT_THROW(planner.replaceModels(no_inverse), Error);
  plan::ModelSet swapped = small.models;
  swapped.forward = plan::copyModel(*small.models.forward);
  planner.replaceModels(swapped);
  SimHand sim(small.models.simulator);
  plan::SimEnvironment env(&sim, Setting::kQuasiStatic);
  plan::MpcConfig mpc;
  mpc.max_steps = 3;
  mpc.success_threshold_m = 1e-6;
  int steps = 0;
  planner.reach(env, small.targets[0], mpc, nullptr, nullptr,
                [&](const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& n) {
                  EXPECT_EQ(s.numel(), small.hand.state_dim);
                  EXPECT_EQ(a.numel(), small.hand.action_dim);
                  EXPECT_FALSE(torch::equal(s, n)) << "the hand moved";
                  planner.replaceModels(small.models);  // between steps: allowed
                  ++steps;
                });
  EXPECT_EQ(steps, 3);
}

// The study's bookkeeping, shared by the in-process run and the one through ROS.
TEST(OnlineStudy, BlocksRowsAndSummaryAreWhatTheCsvSays) {
  plan::OnlineBlocks blocks(4, 10);  // blocks of 4, 4, 2 targets
  const bool reached[10] = {1, 1, 1, 1, 1, 1, 1, 0, 0, 1};
  for (int t = 0; t < 10; ++t) blocks.add(reached[t], 0.001 * (t + 1), 2L * (t + 1), t >= 8, t >= 4 ? "fault" : "healthy");
  EXPECT_THROW(blocks.add(true, 0.0, 21, 1, "fault"), Error) << "more targets than announced";
  plan::OnlineStudyRun run;
  run.blocks = blocks.blocks();
  ASSERT_EQ(run.blocks.size(), 3u);
  EXPECT_EQ(run.blocks[1].first_target, 4);
  EXPECT_EQ(run.blocks[2].targets, 2);
  EXPECT_DOUBLE_EQ(run.blocks[1].success, 0.75);
  EXPECT_NEAR(run.blocks[0].mean_error_mm, 2.5, 1e-9);  // (1 + 2 + 3 + 4) / 4
  EXPECT_EQ(run.blocks[2].steps_end, 20);
  EXPECT_EQ(run.blocks[2].swaps, 1);
  EXPECT_EQ(run.blocks[1].phase, "fault");
  run.fault_step = 8;  // after target 3
  run.declared_step = 10;
  run.first_swap_step = 18;
  // healthy: block 0 (1.0); block 1 is 0.75 (more than 10 points below), block 2 is 0.5: never recovered
  plan::OnlineStudySummary sum = plan::summariseOnlineStudy(run, 4);
  EXPECT_DOUBLE_EQ(sum.healthy_success, 1.0);
  EXPECT_EQ(sum.recovered_after, -1);
  run.blocks[2].success = 0.95;
  sum = plan::summariseOnlineStudy(run, 4);
  EXPECT_EQ(sum.recovered_after, 20 - 8);
  EXPECT_NE(plan::describeOnlineStudy(run, 4).find("declared 2, first swap 10 steps after the fault"), std::string::npos)
      << plan::describeOnlineStudy(run, 4);

  const std::string rows = plan::onlineStudyCsvRows("allegro", Setting::kQuasiStatic, "fatigue 0.4 (all)", true, run, 3);
  EXPECT_EQ(std::count(rows.begin(), rows.end(), '\n'), 3);
  EXPECT_EQ(rows.substr(0, rows.find('\n')), "allegro,quasi_static,fatigue 0.4 (all),on,0,0,4,1.000,2.50,8,0,healthy,8,10,18,3");
  // the key columns name the run as onlineStudyRunKey does
  std::string header = plan::kOnlineStudyCsvHeader;
  std::vector<std::string> names, values;
  std::stringstream hs(header), rs(rows.substr(0, rows.find('\n')));
  for (std::string x; std::getline(hs, x, ',');) names.push_back(x);
  for (std::string x; std::getline(rs, x, ',');) values.push_back(x);
  ASSERT_EQ(names.size(), values.size());
  std::string key;
  for (size_t c : plan::onlineStudyKeyColumns()) key += (key.empty() ? "" : "|") + values[c];
  EXPECT_EQ(key, plan::onlineStudyRunKey("allegro", Setting::kQuasiStatic, "fatigue 0.4 (all)", true, 3));
  EXPECT_THROW(plan::OnlineBlocks(0, 10), Error);
}

// The in-process study: a stream with fatigue 0.4 after 30 targets; a fine-tune is taken after at
// most fine_tune_steps executed steps, so the first adapted model comes at a step the machine's
// load does not move; without adaptation nothing is swapped.
TEST(OnlineStudy, InProcessStreamAdaptsWithinTheFineTuneSpan) {
  const modex::testing::SmallAllegroModels small = modex::testing::trainSmallAllegroModels();
  const auto scenarios = plan::adaptationScenarios(small.hand, {"ffa0"}, {0.4}, {});
  const plan::AdaptationScenario& fatigue = scenarios.back();
  ASSERT_EQ(fatigue.name, "fatigue 0.4 (all)");
  const auto targets = plan::targetsUnderFault(small.models.simulator, fatigue, Setting::kQuasiStatic, 150, 0);
  plan::OnlineStudyConfig cfg;
  cfg.fault_after = 30;
  cfg.block = 10;
  cfg.max_steps = 3;
  cfg.fine_tune_steps = 40;
  cfg.planner = plan::PlannerConfig::defaults(Setting::kQuasiStatic, "allegro");
  cfg.planner.threads = 1;
  cfg.planner.samples = 200;
  cfg.adaptation.calibration_steps = 20;
  cfg.adaptation.window = 5;
  cfg.adaptation.min_samples = 50;
  cfg.adaptation.refit_every = 50;
  cfg.adaptation.epochs = 100;
  cfg.adaptation.learning_rate = 1e-3;
  const plan::OnlineStudyRun on = plan::runOnlineStudy(small.models.simulator, small.models, fatigue, targets, cfg);
  ASSERT_EQ(on.blocks.size(), 15u);
  EXPECT_EQ(on.fault_step, on.blocks[2].steps_end);
  ASSERT_GT(on.declared_step, on.fault_step) << "the fault was not declared";
  ASSERT_GT(on.first_swap_step, on.declared_step) << "no adapted model";
  // the first fine-tune starts once 50 transitions of the fault are kept and is taken within 40 steps
  EXPECT_LE(on.first_swap_step, on.declared_step + 50 + 40 + 1);
  const double first_faulty = on.blocks[3].success;
  const double last = (on.blocks[12].success + on.blocks[13].success + on.blocks[14].success) / 3;
  const double last_mm = (on.blocks[12].mean_error_mm + on.blocks[13].mean_error_mm + on.blocks[14].mean_error_mm) / 3;
  std::printf("in-process stream: healthy %.2f, first faulty block %.2f (%.1f mm), last three %.2f (%.1f mm); "
              "declared %ld, swapped %ld steps after the fault, %d swaps\n",
              on.blocks[0].success, first_faulty, on.blocks[3].mean_error_mm, last, last_mm,
              on.declared_step - on.fault_step, on.first_swap_step - on.fault_step, on.blocks.back().swaps);
  // measured (seeds 0-4, this machine): first faulty block 0.00 (40-42 mm), last three 0.77-0.87 (10.6-11.5 mm),
  // swapped 90 steps after the fault (declared 5-6 + 45 to fill the buffer + 40)
  EXPECT_GE(last, first_faulty + 0.3) << "the adapted models reach again";
  EXPECT_LT(last_mm, 0.6 * on.blocks[3].mean_error_mm);
  cfg.adapt = false;
  const plan::OnlineStudyRun off = plan::runOnlineStudy(small.models.simulator, small.models, fatigue, targets, cfg);
  EXPECT_EQ(off.first_swap_step, -1);
  EXPECT_EQ(off.blocks.back().phase, "off");
  EXPECT_LE(off.blocks.back().success, first_faulty + 0.2) << "without adaptation the fault stays";
  std::printf("without adaptation: last block %.2f (%.1f mm)\n", off.blocks.back().success,
              off.blocks.back().mean_error_mm);
}
