// Gestures in simulation: for each hand with gesture conventions, small
// quasi-static internal models are trained from random exploration, every
// library gesture is realised by the planner on the MuJoCo hand, and the pose
// reached must pass the gesture's geometric check (config/gestures/<hand>.yaml).
#include <gtest/gtest.h>

#include <cstdio>

#include "modex/core/error.h"
#include "modex/core/explore.h"
#include "modex/gesture/gesture_planner.h"
#include "modex/learn/trainer.h"
#include "small_models.h"

using namespace modex;
using namespace modex::gesture;

namespace {

struct HandCase {
  std::string hand;
  int transitions;  // quasi-static exploration
  // how many of the six must pass their check: all on Allegro, XHAND and Shadow; MyoHand
  // passes some, and which ones varies with the models (docs/gestures.md says why)
  int must_pass;
};

void PrintTo(const HandCase& c, std::ostream* os) { *os << c.hand; }

plan::ModelSet trainModels(const std::shared_ptr<const SimModel>& sim, int transitions) {
  ExploreConfig e;
  e.setting = Setting::kQuasiStatic;
  e.transitions = transitions;
  e.seed = 1;
  return modex::testing::trainSmallQuasiStaticModels(explore(sim, e), {256, 256});
}

class GestureInSim : public ::testing::TestWithParam<HandCase> {};

TEST_P(GestureInSim, LibraryGesturesPassTheirChecks) {
  const HandCase c = GetParam();
  const HandDescription hand = loadHand(c.hand);
  const auto sim = SimModel::load(hand);
  const GestureConventions conventions = loadConventions(hand);
  const GestureLibrary library = GestureLibrary::load(GestureLibrary::defaultPath(c.hand), c.hand);
  // the six gestures the issue names, each with a check
  for (const char* name : {"thumbs_up", "ok", "scissors", "rock_and_roll", "call", "finger_gun"}) {
    ASSERT_NE(library.find(name), nullptr) << name;
    ASSERT_TRUE(library.find(name)->check.has_value()) << name;
  }
  ASSERT_EQ(library.exemplars().size(), 2u);
  GesturePlanner planner(hand, trainModels(sim, c.transitions), GestureConfig::defaults(c.hand));
  int passed = 0;
  for (const auto& g : library.gestures()) {
    const GestureTrial t = tryGestureInSim(sim, planner, conventions, g, 1);
    std::printf("[ gesture  ] %s %-14s %s  %s\n", c.hand.c_str(), g.name.c_str(), t.passed ? "pass" : "FAIL",
                t.check.report.c_str());
    passed += t.passed;
    if (c.must_pass == 6) {
      EXPECT_TRUE(t.passed) << c.hand << " " << g.name << ": " << t.check.report;
      EXPECT_LE(t.result.final_cost, t.result.predicted_cost + 0.1) << "the prediction is far from the hand";
    }
    EXPECT_TRUE(torch::isfinite(t.result.final_state).all().item<bool>());
  }
  EXPECT_GE(passed, c.must_pass) << c.hand;
}

INSTANTIATE_TEST_SUITE_P(Hands, GestureInSim,
                         ::testing::Values(HandCase{"allegro", 8000, 6}, HandCase{"xhand", 10000, 6},
                                           HandCase{"shadow", 10000, 6}, HandCase{"myohand", 10000, 3}),
                         [](const auto& info) { return info.param.hand; });

TEST(GestureChecks, MeasureWhatTheySay) {
  // a straight hand: every finger extended, no tips together
  const HandDescription hand = loadHand("allegro");
  SimHand h(hand);
  h.reset(0);
  mj_resetData(h.model().mj(), h.mjdata());
  mj_kinematics(h.model().mj(), h.mjdata());
  const GestureConventions c = loadConventions(hand);
  for (double e : fingerExtensions(c, h)) EXPECT_NEAR(e, 1.0, 1e-9);
  GestureCheck open;
  open.extended = {"index", "middle", "ring", "thumb"};
  EXPECT_TRUE(evaluateCheck(open, c, h).passed);
  GestureCheck fist;
  fist.curled = {"index"};
  fist.touch = {{"thumb", "index"}};
  const CheckOutcome r = evaluateCheck(fist, c, h);
  EXPECT_FALSE(r.passed);
  EXPECT_EQ(r.failures.size(), 2u);
  GestureCheck unknown;
  unknown.extended = {"little"};
  EXPECT_THROW(evaluateCheck(unknown, c, h), Error);
}

}  // namespace
