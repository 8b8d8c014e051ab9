// SimHand: repeatable episodes, refused commands, faults, the action maps.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "modex/core/error.h"
#include "modex/core/random_drive.h"
#include "modex/core/sim_hand.h"

using namespace modex;

namespace {
std::vector<double> runEpisode(const std::shared_ptr<const SimModel>& model, std::uint64_t seed, int steps) {
  SimHand hand(model);
  hand.reset(seed);
  for (int i = 0; i < steps; ++i) {
    hand.setAction(hand.randomAction());
    hand.controlStep(Setting::kSequential);
  }
  const mjData* d = hand.mjdata();
  std::vector<double> out(d->qpos, d->qpos + model->mj()->nq);
  out.insert(out.end(), d->qvel, d->qvel + model->mj()->nv);
  const Eigen::VectorXd tips = hand.fingertips();
  out.insert(out.end(), tips.data(), tips.data() + tips.size());
  return out;
}
}  // namespace

TEST(SimHand, AnEpisodeIsBitIdenticalForASeed) {
  for (const char* name : {"allegro", "myohand"}) {
    const auto model = SimModel::load(loadHand(name));
    const auto a = runEpisode(model, 42, 200), b = runEpisode(model, 42, 200), c = runEpisode(model, 43, 200);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0) << name;
    EXPECT_NE(std::memcmp(a.data(), c.data(), a.size() * sizeof(double)), 0) << name << ": the seed must matter";
  }
}

TEST(SimHand, ResetRestoresTheInitialStateWithinJointRanges) {
  SimHand hand(loadHand("allegro"));
  const Eigen::VectorXd initial = hand.fingertips();
  hand.setAction(Eigen::VectorXd::Ones(16));
  hand.stepFrames(200);
  EXPECT_GT((hand.fingertips() - initial).norm(), 0.01);
  hand.reset(0);
  EXPECT_EQ(hand.time(), 0.0);
  EXPECT_EQ((hand.fingertips() - initial).norm(), 0.0);
  const mjModel* m = hand.model().mj();
  for (int j = 0; j < m->njnt; ++j) {
    const double q = hand.mjdata()->qpos[m->jnt_qposadr[j]];
    EXPECT_GE(q, m->jnt_range[2 * j]);
    EXPECT_LE(q, m->jnt_range[2 * j + 1]);
  }
}

TEST(SimHand, RefusesWrongLengthAndNonFiniteActionsAndKeepsTheLastValidOne) {
  SimHand hand(loadHand("shadow"));
  Eigen::VectorXd good = Eigen::VectorXd::Constant(20, 0.3);
  ASSERT_TRUE(hand.setAction(good));
  const std::vector<double> ctrl(hand.mjdata()->ctrl, hand.mjdata()->ctrl + 20);
  std::string why;
  EXPECT_FALSE(hand.setAction(Eigen::VectorXd::Zero(19), &why));
  EXPECT_NE(why.find("19 values"), std::string::npos) << why;
  EXPECT_NE(why.find("expects 20"), std::string::npos) << why;
  Eigen::VectorXd nan = good;
  nan[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(hand.setAction(nan, &why));
  EXPECT_NE(why.find("action[4]"), std::string::npos) << why;
  nan[4] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(hand.setAction(nan, &why));
  EXPECT_EQ(hand.action(), good);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(hand.mjdata()->ctrl[i], ctrl[i]);
  hand.stepFrames(50);
  EXPECT_TRUE(hand.fingertips().allFinite());
}

TEST(SimHand, ClipsActionsToTheUnitBox) {
  SimHand hand(loadHand("allegro"));
  Eigen::VectorXd a = Eigen::VectorXd::Constant(16, 3.0);
  a[0] = -7.0;
  ASSERT_TRUE(hand.setAction(a));
  EXPECT_EQ(hand.action()[0], -1.0);
  EXPECT_EQ(hand.action()[1], 1.0);
  const mjModel* m = hand.model().mj();
  EXPECT_DOUBLE_EQ(hand.mjdata()->ctrl[0], m->actuator_ctrlrange[0]);
  EXPECT_DOUBLE_EQ(hand.mjdata()->ctrl[1], m->actuator_ctrlrange[3]);
}

TEST(SimHand, MyoHandMapsActionsToActivationsAsMyoSuiteDoes) {
  SimHand hand(loadHand("myohand"));
  Eigen::VectorXd a = Eigen::VectorXd::Zero(39);
  a[0] = 1.0;
  a[1] = -1.0;
  a[2] = 0.5;
  ASSERT_TRUE(hand.setAction(a));
  EXPECT_NEAR(hand.mjdata()->ctrl[0], 1.0 / (1.0 + std::exp(-2.5)), 1e-12);
  EXPECT_NEAR(hand.mjdata()->ctrl[1], 1.0 / (1.0 + std::exp(7.5)), 1e-12);
  EXPECT_NEAR(hand.mjdata()->ctrl[2], 0.5, 1e-12);
}

TEST(SimHand, BrokenActuatorIsForcedToZeroAndChangesTheMotion) {
  const auto model = SimModel::load(loadHand("myohand"));
  SimHand healthy(model), faulty(model);
  const int fdp2 = 12;  // FDP2, the index finger's deep flexor
  ASSERT_EQ(model->description().actuators[fdp2], "FDP2");
  faulty.setFault(fdp2, FaultKind::kBroken);
  Eigen::VectorXd a = Eigen::VectorXd::Constant(39, -1.0);
  a[fdp2] = 1.0;
  a[8] = 1.0;  // FDS2 still flexes the index a little
  healthy.setAction(a);
  faulty.setAction(a);
  EXPECT_EQ(faulty.mjdata()->ctrl[fdp2], 0.0);
  EXPECT_GT(healthy.mjdata()->ctrl[fdp2], 0.9);
  healthy.stepFrames(300);
  faulty.stepFrames(300);
  const Eigen::Vector3d index_healthy = healthy.fingertips().segment<3>(3), index_faulty = faulty.fingertips().segment<3>(3);
  EXPECT_GT((index_healthy - index_faulty).norm(), 0.005) << "the broken flexor should leave the index less curled";
  faulty.clearFaults();
  faulty.setAction(a);
  EXPECT_EQ(faulty.mjdata()->ctrl[fdp2], healthy.mjdata()->ctrl[fdp2]);
}

TEST(SimHand, FatigueScalesTheControl) {
  SimHand hand(loadHand("myohand"));
  Eigen::VectorXd a = Eigen::VectorXd::Constant(39, 1.0);
  hand.setAction(a);
  const double full = hand.mjdata()->ctrl[5];
  hand.setFault(5, FaultKind::kFatigue, 0.4);
  EXPECT_NEAR(hand.mjdata()->ctrl[5], 0.4 * full, 1e-12);
  EXPECT_EQ(hand.fault(5), FaultKind::kFatigue);
  EXPECT_THROW(hand.setFault(5, FaultKind::kFatigue, 1.5), Error);
  EXPECT_THROW(hand.setFault(5, FaultKind::kFatigue, std::nan("")), Error);
  EXPECT_THROW(hand.setFault(39, FaultKind::kBroken), Error);
}

TEST(SimHand, FingertipsAreInTheHandFrame) {
  // Shadow's state frame is the fixed forearm: moving the wrist moves the tips in it.
  SimHand hand(loadHand("shadow"));
  Eigen::VectorXd a = Eigen::VectorXd::Zero(20);
  hand.setAction(a);
  hand.stepFrames(300);
  const Eigen::VectorXd before = hand.fingertips();
  a[0] = 1.0;  // WRJ2 to its upper limit
  hand.setAction(a);
  hand.stepFrames(300);
  EXPECT_GT((hand.fingertips() - before).norm(), 0.02);
  for (int k = 0; k < 5; ++k) EXPECT_GT(hand.fingertips()[3 * k + 2], 0.2) << "fingers point along +z, beyond the wrist";
}

TEST(Settling, ReportsStartDependencePerFingertipAndItsMean) {
  const auto model = SimModel::load(loadHand("robotiq"));
  const SettlingReport r = measureSettling(model, 6);
  ASSERT_EQ(r.start_dependence_per_tip.size(), 3);
  EXPECT_TRUE(r.start_dependence_per_tip.allFinite());
  EXPECT_NEAR(r.start_dependence_per_tip.mean(), r.start_dependence, 1e-12);
  EXPECT_GE(r.start_dependence_per_tip.minCoeff(), 0.0);
  // a position-servoed hand forgets where it started within its hold (docs/hands.md: 0.5 mm)
  EXPECT_LT(r.start_dependence, 0.005);
  EXPECT_LT(r.drift, 0.005);
}
