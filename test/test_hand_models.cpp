// The five hand models: their YAML matches the paper's table, the MJCF matches
// the YAML, the URDF matches the MJCF, and each hand is physically sane.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "modex/core/error.h"
#include "modex/core/random_drive.h"
#include "modex/core/sim_hand.h"
#include "modex/core/urdf_kinematics.h"

using namespace modex;
namespace fs = std::filesystem;

namespace {

struct TableRow {
  const char* name;
  int fingers, state, action, joints, skip_qs, skip_seq;
  double threshold_m;
};
// The paper's Tables 4 and 5 (XHAND: hands.md; its skip frames are the project's 10 Hz choice). MyoHand's
// sequential 25 frames of 2 ms are the paper's 5 frames of the authors' 10 ms (myohand.yaml says why).
const TableRow kTable[] = {
    {"robotiq", 3, 9, 11, 11, 150, 10, 0.015},  {"allegro", 4, 12, 16, 16, 50, 10, 0.015},
    {"shadow", 5, 15, 20, 24, 200, 10, 0.015},  {"myohand", 5, 15, 39, 23, 100, 25, 0.0125},
    {"xhand", 5, 15, 12, 12, 100, 50, 0.015},
};

class EachHand : public ::testing::TestWithParam<TableRow> {};

std::string tempFile(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("modex_test_" + std::to_string(::getpid()) + "_" + name);
  std::ofstream(p) << text;
  return p.string();
}

}  // namespace

TEST(HandRegistry, KnowsExactlyTheFiveHands) {
  EXPECT_EQ(knownHands(), (std::vector<std::string>{"allegro", "myohand", "robotiq", "shadow", "xhand"}));
}

TEST_P(EachHand, YamlMatchesThePapersTable) {
  const TableRow row = GetParam();
  const HandDescription d = loadHand(row.name);
  EXPECT_EQ(d.name, row.name);
  EXPECT_EQ(d.state_dim, row.state);
  EXPECT_EQ(d.action_dim, row.action);
  EXPECT_EQ(d.joint_dim, row.joints);
  EXPECT_EQ(static_cast<int>(d.fingertips.size()), row.fingers);
  EXPECT_EQ(d.skip_frames_quasi_static, row.skip_qs);
  EXPECT_EQ(d.skip_frames_sequential, row.skip_seq);
  EXPECT_DOUBLE_EQ(d.success_threshold_m, row.threshold_m);
  for (const auto& tip : d.fingertips) EXPECT_NE(tip.find("tip"), std::string::npos) << tip;
}

TEST_P(EachHand, MjcfHasExactlyTheYamlsDimsAndNames) {
  const HandDescription d = loadHand(GetParam().name);
  const auto model = SimModel::load(d);  // throws on any mismatch
  const mjModel* m = model->mj();
  EXPECT_EQ(m->nu, d.action_dim);
  EXPECT_EQ(m->njnt, d.joint_dim);
  EXPECT_EQ(model->fingertipSiteIds().size(), d.fingertips.size());
  // the YAML's actuator order is the model's: action i drives actuator i
  for (int i = 0; i < d.action_dim; ++i) EXPECT_EQ(model->actuatorIds()[i], i) << d.actuators[i];
  if (d.name == "myohand") {
    for (int i = 0; i < m->nu; ++i) {
      EXPECT_EQ(m->actuator_dyntype[i], mjDYN_MUSCLE) << d.actuators[i];
      EXPECT_EQ(m->actuator_trntype[i], mjTRN_TENDON) << d.actuators[i];
    }
  }
  if (d.name == "shadow") {  // four distal pairs share one tendon actuator each
    int tendon_actuators = 0;
    for (int i = 0; i < m->nu; ++i) tendon_actuators += m->actuator_trntype[i] == mjTRN_TENDON;
    EXPECT_EQ(tendon_actuators, 4);
    EXPECT_EQ(m->ntendon, 4);
  }
}

TEST_P(EachHand, UrdfForwardKinematicsMatchesTheSimulator) {
  const HandDescription d = loadHand(GetParam().name);
  SimHand hand(d);
  UrdfKinematics urdf(d.urdf_path);
  const mjModel* m = hand.model().mj();
  mjData* data = hand.mjdata();
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    std::map<std::string, double> q;
    for (int j = 0; j < m->njnt; ++j) {
      std::uniform_real_distribution<double> in_range(m->jnt_range[2 * j], m->jnt_range[2 * j + 1]);
      const double v = in_range(rng);
      data->qpos[m->jnt_qposadr[j]] = v;
      q[hand.model().jointNames()[j]] = v;
    }
    mj_kinematics(m, data);
    const Eigen::VectorXd tips = hand.fingertips();
    for (size_t k = 0; k < d.fingertips.size(); ++k) {
      const Eigen::Vector3d p = urdf.linkPose(d.fingertips[k], d.hand_frame, q).translation();
      EXPECT_LT((p - tips.segment<3>(3 * k)).norm(), 1e-6) << d.fingertips[k] << " trial " << trial;
    }
  }
  EXPECT_EQ(urdf.jointNames().size(), static_cast<size_t>(d.joint_dim));
}

// Minutes of sim time under random actions: stable, within its limits, and
// with fingertips sweeping a workspace of a real hand's size.
TEST_P(EachHand, StableUnderRandomActionsWithARealisticWorkspace) {
  const HandDescription d = loadHand(GetParam().name);
  SimHand hand(d);
  hand.reset(11);
  for (Setting setting : {Setting::kSequential, Setting::kQuasiStatic}) {
    const auto r = driveRandomly(hand, setting, setting == Setting::kSequential ? 90.0 : 30.0);
    SCOPED_TRACE(settingName(setting));
    EXPECT_TRUE(r.all_finite);
    EXPECT_EQ(r.instabilities, 0);
    EXPECT_LT(r.max_joint_limit_violation, 0.1);
    EXPECT_LT(r.max_fingertip_speed, 10.0);     // m/s: fast for a finger, far below an explosion
    EXPECT_LT(r.max_fingertip_distance, 0.5);   // m from the hand frame
    const Eigen::VectorXd extent = r.extent();
    for (int k = 0; k < extent.size(); ++k) {
      EXPECT_GT(extent[k], 0.05) << d.fingertips[k];  // sweeps at least 5 cm
      EXPECT_LT(extent[k], 0.45) << d.fingertips[k];
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Hands, EachHand, ::testing::ValuesIn(kTable),
                         [](const auto& info) { return std::string(info.param.name); });

// ---- bad input ---------------------------------------------------------------

TEST(HandDescriptionErrors, UnknownHandListsTheKnownOnes) {
  try {
    loadHand("allegr0");
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("unknown hand 'allegr0'"), std::string::npos) << msg;
    for (const char* h : {"robotiq", "allegro", "shadow", "myohand", "xhand"}) {
      EXPECT_NE(msg.find(h), std::string::npos) << msg;
    }
  }
}

TEST(HandDescriptionErrors, MalformedYamlNamesFileAndLine) {
  const std::string path = tempFile("bad.yaml", "name: x\ndims: {state: 3,, action\n");
  try {
    loadHandFile(path);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("malformed YAML"), std::string::npos) << e.what();
  }
}

TEST(HandDescriptionErrors, MissingOrWrongFieldIsNamed) {
  std::ifstream in(loadHand("allegro").yaml_path);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  const std::string no_threshold = text.substr(0, text.find("success_threshold_m"));
  try {
    loadHandFile(tempFile("nothreshold.yaml", no_threshold));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing field 'success_threshold_m'"), std::string::npos) << e.what();
  }
  std::string bad_type = text;
  bad_type.replace(bad_type.find("state: 12"), 9, "state: lots");
  try {
    loadHandFile(tempFile("badtype.yaml", bad_type));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("field 'state'"), std::string::npos) << e.what();
  }
}

TEST(HandDescriptionErrors, MissingModelFileGivesItsPath) {
  std::ifstream in(loadHand("allegro").yaml_path);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  text.replace(text.find("models/allegro/allegro.xml"), 26, "models/allegro/missing.xml");
  try {
    loadHandFile(tempFile("missing.yaml", text));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("models/allegro/missing.xml"), std::string::npos) << e.what();
  }
}

TEST(HandDescriptionErrors, YamlThatDisagreesWithTheModelIsRefused) {
  HandDescription d = loadHand("allegro");
  d.actuators[3] = "no_such_actuator";
  EXPECT_THROW(SimModel::load(d), Error);
  d = loadHand("allegro");
  d.action_dim = 15;
  try {
    SimModel::load(d);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("16 actuators"), std::string::npos) << e.what();
  }
}

TEST(HandDescriptionErrors, BrokenMjcfIsAnErrorNotAnExit) {
  HandDescription d = loadHand("allegro");
  d.mjcf_path = tempFile("broken.xml", "<mujoco><worldbody><body><geom type='nonsense'/></body></worldbody></mujoco>");
  EXPECT_THROW(SimModel::load(d), Error);
}
