// The adaptation study (issue 16, the paper's Fig. 4(b)): fault scenarios, data
// gathered under a fault, and a forward model that recovers its accuracy by
// fine-tuning on them.
#include <gtest/gtest.h>

#include "modex/core/error.h"
#include "modex/plan/adaptation_study.h"

using namespace modex;

namespace {

plan::AdaptationConfig quick() {
  plan::AdaptationConfig c;
  c.setting = Setting::kQuasiStatic;
  c.finetune_samples = 1000;
  c.eval_samples = 300;
  c.finetune_epochs = 8;
  return c;
}

}  // namespace

TEST(Adaptation, ScenariosCoverTheHandAndRefuseUnknownActuators) {
  const HandDescription hand = loadHand("allegro");
  const auto s = plan::adaptationScenarios(hand, {}, {0.8, 0.4}, {});
  ASSERT_EQ(s.size(), 6u);  // 4 broken, spread over the actuators; 2 fatigue levels on all
  std::vector<int> ids;
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(s[k].kind, FaultKind::kBroken);
    ASSERT_EQ(s[k].actuators.size(), 1u);
    ids.push_back(s[k].actuators[0]);
    EXPECT_EQ(s[k].name, "broken " + hand.actuators[ids.back()]);
  }
  EXPECT_LT(ids.front(), hand.action_dim / 4);        // one in the first quarter ...
  EXPECT_GE(ids.back(), 3 * hand.action_dim / 4);     // ... one in the last
  EXPECT_EQ(s[4].kind, FaultKind::kFatigue);
  EXPECT_EQ(s[4].actuators.size(), static_cast<size_t>(hand.action_dim));
  EXPECT_DOUBLE_EQ(s[5].scale, 0.4);
  const auto named = plan::adaptationScenarios(hand, {hand.actuators[2]}, {}, {hand.actuators[0], hand.actuators[1]});
  ASSERT_EQ(named.size(), 1u);
  EXPECT_EQ(named[0].actuators, std::vector<int>{2});
  try {
    plan::adaptationScenarios(hand, {"no_such_joint"}, {}, {});
    FAIL() << "an unknown actuator was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_joint"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find(hand.actuators[0]), std::string::npos) << "the known ones are listed";
  }
  EXPECT_THROW(plan::adaptationScenarios(hand, {}, {1.5}, {}), Error);
  EXPECT_THROW(plan::adaptationScenarios(hand, {}, {NAN}, {}), Error);
}

TEST(Adaptation, DataUnderAFaultDifferOnlyWhereTheFaultActs) {
  auto sim = SimModel::load(loadHand("allegro"));
  const plan::AdaptationConfig cfg = quick();
  plan::AdaptationScenario none{"fatigue 1", FaultKind::kFatigue, {0, 1, 2}, 1.0};
  plan::AdaptationScenario broken{"broken", FaultKind::kBroken, {5}, 0.0};
  const TransitionSet a = plan::exploreWithFault(sim, none, cfg, 120, 3);
  const TransitionSet b = plan::exploreWithFault(sim, none, cfg, 120, 3);
  const TransitionSet c = plan::exploreWithFault(sim, broken, cfg, 120, 3);
  ASSERT_EQ(a.size(), 120u);
  EXPECT_EQ(a.states, b.states) << "deterministic for a seed";
  EXPECT_EQ(a.actions, c.actions) << "the same commands are sent";
  EXPECT_NE(a.next_states, c.next_states) << "a broken actuator changes where the fingers go";
  EXPECT_THROW(plan::exploreWithFault(sim, none, cfg, 0, 3), Error);
  plan::AdaptationScenario out_of_range{"bad", FaultKind::kBroken, {99}, 0.0};
  EXPECT_THROW(plan::exploreWithFault(sim, out_of_range, cfg, 10, 3), Error);
}

// A healthy model loses accuracy when an actuator breaks or fatigues, and
// fine-tuning on 1,000 samples under the fault wins it back; the model given is
// not changed.
TEST(Adaptation, FineTuningRecoversThePredictionErrorAfterAFault) {
  const HandDescription hand = loadHand("allegro");
  auto sim = SimModel::load(hand);
  ExploreConfig ec;
  ec.setting = Setting::kQuasiStatic;
  ec.transitions = 4000;
  ec.seed = 1;
  const TransitionSet data = explore(sim, ec);
  learn::TrainConfig tc = learn::defaultTrainConfig(learn::ModelKind::kForward, Setting::kQuasiStatic);
  tc.hidden = {128, 128};
  tc.epochs = 40;
  tc.learning_rate = 1e-3;
  const learn::TrainResult r = learn::train(data, tc);
  learn::InternalModel model(r.info, r.net);
  ec.transitions = 300;
  ec.seed = 2;
  const TransitionSet healthy_eval = explore(sim, ec);

  const auto scenarios = plan::adaptationScenarios(hand, {}, {0.4}, {});
  const torch::Tensor before = model.net()->parameters()[0].clone();
  for (const auto& s : {scenarios[1], scenarios.back()}) {  // a broken actuator; fatigue 0.4 everywhere
    const plan::AdaptationCurve c = plan::runAdaptationScenario(sim, model, healthy_eval, s, quick());
    ASSERT_EQ(c.epoch_error_mm.size(), 8u);
    std::printf("%s: healthy %.2f mm, after the fault %.2f mm, fine-tuned %.2f mm\n", s.name.c_str(),
                c.healthy_error_mm, c.unchanged_error_mm, c.epoch_error_mm.back());
    EXPECT_GT(c.unchanged_error_mm, 1.2 * c.healthy_error_mm) << s.name << ": the fault should show";
    EXPECT_LT(c.epoch_error_mm.back(), 0.8 * c.unchanged_error_mm) << s.name << ": fine-tuning should recover";
  }
  EXPECT_TRUE(torch::equal(before, model.net()->parameters()[0])) << "the healthy model was trained in place";
}
