// The in-hand scene behind the hand interface (InHandSim, what sim_hand_node
// serves with ~scene): its hand is the MyoHand of the URDF that rviz and
// robot_state_publisher show, the held action and refusals are SimHand's, and
// resets, goals and the episode end follow InHandEnv.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "modex/core/inhand_sim.h"
#include "modex/core/urdf_kinematics.h"

using namespace modex;

namespace {

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// URDF forward kinematics of the snapshot's joints, fingertips in the hand frame.
Eigen::VectorXd urdfTips(const UrdfKinematics& urdf, const InHandSim& sim, const HandSnapshot& s) {
  std::map<std::string, double> q;
  for (size_t j = 0; j < sim.jointNames().size(); ++j) q[sim.jointNames()[j]] = s.joint_positions[j];
  Eigen::VectorXd tips(3 * sim.description().fingertips.size());
  for (size_t k = 0; k < sim.description().fingertips.size(); ++k) {
    tips.segment<3>(3 * k) = urdf.linkPose(sim.description().fingertips[k], sim.description().hand_frame, q).translation();
  }
  return tips;
}

}  // namespace

TEST(InHandSim, ItsHandIsTheMyoHandOfTheUrdfInTheHandFrame) {
  InHandSim sim("reorient8", 4, "capsule_large");
  const HandDescription& d = sim.description();
  EXPECT_EQ(d.name, "myohand");
  ASSERT_EQ(static_cast<int>(sim.jointNames().size()), d.joint_dim) << "the object's joint is not the hand's";
  // the same joints, in the same order, as the plain MyoHand (so models and tools see one hand)
  EXPECT_EQ(sim.jointNames(), SimModel::load(d)->jointNames());
  const UrdfKinematics urdf(d.urdf_path);
  EXPECT_EQ(std::set<std::string>(urdf.jointNames().begin(), urdf.jointNames().end()),
            std::set<std::string>(sim.jointNames().begin(), sim.jointNames().end()));

  // robot_state_publisher's fingertips (URDF) are the scene's, at the palm-up start and after moving
  HandSnapshot s = sim.snapshot();
  EXPECT_LT((urdfTips(urdf, sim, s) - s.fingertips).cwiseAbs().maxCoeff(), 1e-6);
  Eigen::VectorXd a(sim.actionDim());
  for (int i = 0; i < a.size(); ++i) a[i] = std::sin(0.9 * i);
  ASSERT_TRUE(sim.setAction(a));
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(sim.step(nullptr));
  const HandSnapshot moved = sim.snapshot();
  EXPECT_GT((moved.fingertips - s.fingertips).norm(), 1e-3) << "the muscles should move the fingertips";
  // After mj_step the sites are those of the qpos before the last frame (as in
  // SimHand and InHandEnv), so the scene's kinematics of the joints published
  // are taken on a copy of the data.
  const mjModel* m = sim.env().model().mj();
  mjData* now = mj_makeData(m);
  mj_copyData(now, m, sim.env().mjdata());
  mj_kinematics(m, now);
  const int forearm = mj_name2id(m, mjOBJ_BODY, d.hand_frame.c_str());
  const Eigen::Isometry3d h = sim.handFrame();
  std::map<std::string, double> q;
  for (size_t j = 0; j < sim.jointNames().size(); ++j) q[sim.jointNames()[j]] = moved.joint_positions[j];
  for (size_t k = 0; k < d.fingertips.size(); ++k) {
    const int site = sim.env().model().fingertip_sites[k];
    const Eigen::Vector3d world(now->site_xpos + 3 * site);
    EXPECT_LT((h * urdf.linkPose(d.fingertips[k], d.hand_frame, q).translation() - world).norm(), 1e-6) << d.fingertips[k];
  }
  // the hand frame is the scene's fixed root: the same after moving as the body's pose
  EXPECT_LT((h.translation() - Eigen::Vector3d(now->xpos + 3 * forearm)).norm(), 1e-12);
  mj_deleteData(now);

  // the world-frame task state's tips are the hand-frame tips placed by the hand frame
  const Eigen::VectorXd world = sim.state();
  for (int k = 0; k < 5; ++k) {
    EXPECT_LT((h * Eigen::Vector3d(moved.fingertips.segment<3>(3 * k)) - world.segment<3>(3 * k)).norm(), 1e-9);
  }
  // palm up as rviz shows it: the hand link's palm normal (-y, the YAML's frame note) points up
  ASSERT_TRUE(sim.reset(4, "capsule_large", nullptr, nullptr));
  const HandSnapshot start = sim.snapshot();
  for (size_t j = 0; j < sim.jointNames().size(); ++j) q[sim.jointNames()[j]] = start.joint_positions[j];
  EXPECT_GT((h.linear() * urdf.linkPose("hand", d.hand_frame, q).linear() * -Eigen::Vector3d::UnitY()).z(), 0.9);
}

TEST(InHandSim, TheHeldActionIsRefusedAsSimHandsIs) {
  InHandSim sim("target2", 0, "");
  EXPECT_EQ(sim.action(), Eigen::VectorXd::Zero(39));
  std::string why;
  EXPECT_FALSE(sim.setAction(Eigen::VectorXd::Zero(5), &why));
  EXPECT_TRUE(contains(why, "5 values")) << why;
  Eigen::VectorXd a = Eigen::VectorXd::Constant(39, 2.0);
  a[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(sim.setAction(a, &why));
  EXPECT_TRUE(contains(why, "action[3] (FCR) is not finite")) << why;
  EXPECT_EQ(sim.action(), Eigen::VectorXd::Zero(39)) << "the last valid action stays";
  a[3] = 0;
  ASSERT_TRUE(sim.setAction(a));
  EXPECT_EQ(sim.action().maxCoeff(), 1.0) << "clipped to [-1, 1]";
}

TEST(InHandSim, ResetTakesAVariantAndAGoalAndRefusesBadOnesChangingNothing) {
  InHandSim sim("reorient8", 1, "");
  std::string why;
  ASSERT_TRUE(sim.reset(7, "box_small", nullptr, &why)) << why;
  EXPECT_EQ(sim.env().variant(), "box_small");
  const Eigen::Vector4d drawn = sim.env().goalQuaternion();
  const Eigen::VectorXd start = sim.state();
  ASSERT_TRUE(sim.reset(7, "box_small", nullptr, &why));
  EXPECT_EQ(sim.env().goalQuaternion(), drawn) << "the seed fixes the goal";
  EXPECT_EQ(sim.state(), start);

  const Eigen::Vector4d given(std::cos(0.3), std::sin(0.3), 0, 0);
  ASSERT_TRUE(sim.reset(7, "cylinder_small", &given, &why)) << why;
  EXPECT_EQ(sim.env().variant(), "cylinder_small");
  EXPECT_LT((sim.env().goalQuaternion() - given).norm(), 1e-12);

  const Eigen::VectorXd before = sim.state();
  EXPECT_FALSE(sim.reset(8, "pyramid", nullptr, &why));
  EXPECT_TRUE(contains(why, "'pyramid'") && contains(why, "ellipsoid_small") && contains(why, "cylinder_large")) << why;
  const Eigen::Vector4d long_q(1, 1, 0, 0), nan_q(std::nan(""), 0, 0, 1);
  EXPECT_FALSE(sim.reset(8, "box_large", &long_q, &why));
  EXPECT_TRUE(contains(why, "not a unit quaternion")) << why;
  EXPECT_FALSE(sim.reset(8, "box_large", &nan_q, &why));
  EXPECT_TRUE(contains(why, "non-finite")) << why;
  EXPECT_FALSE(sim.setGoal(long_q, &why));
  EXPECT_EQ(sim.env().variant(), "cylinder_small") << "nothing changed";
  EXPECT_LT((sim.env().goalQuaternion() - given).norm(), 1e-12);
  EXPECT_EQ(sim.state(), before);
}

TEST(InHandSim, StepsAfterTheEpisodeEndedAreRefusedUntilReset) {
  InHandSim sim("reorient8", 2, "box_large");
  std::string why;
  for (int k = 0; k < 50; ++k) ASSERT_TRUE(sim.step(&why)) << "step " << k << ": " << why;
  EXPECT_TRUE(sim.done());
  const Eigen::VectorXd end = sim.state();
  EXPECT_FALSE(sim.step(&why));
  EXPECT_TRUE(contains(why, "ended") && contains(why, "reset")) << why;
  EXPECT_EQ(sim.state(), end) << "nothing simulated";
  ASSERT_TRUE(sim.reset(2, "box_large", nullptr, &why));
  EXPECT_FALSE(sim.done());
  EXPECT_TRUE(sim.step(&why)) << why;
}
