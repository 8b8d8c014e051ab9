// The XHAND's real-world rotation (issue 15) in the core, learner and planner:
// the task's state and angles, the in-hand layouts, an XHAND factorized model
// over a joint hand model (refusals, frozen hand, file, fast rollout) and the
// rotation cost and MPC. Synthetic data of a known system: no ROS, no simulator.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include "modex/core/error.h"
#include "modex/core/inhand_layout.h"
#include "modex/core/rotation_task.h"
#include "modex/plan/inhand_planner.h"

namespace fs = std::filesystem;
using namespace modex;
using learn::InHandMethod;

namespace {

std::string scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("modex_test_rotation_" + std::to_string(getpid()));
  fs::create_directories(p);
  return (p / name).string();
}

template <class F>
void expectError(F f, const std::string& words) {
  try {
    f();
    ADD_FAILURE() << "no error (expected one naming '" << words << "')";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
  }
}

// A known system: the joints move halfway to their targets each step, the object's
// yaw turns by 0.05 rad per unit of the first target and its image position drifts with it.
TransitionSet xhandData(int episodes, int steps, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  TransitionSet d;
  d.hand = "xhand";
  d.state_dim = kRotationStateDim;
  d.action_dim = kRotationHandDim;
  for (int e = 0; e < episodes; ++e) {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(12);
    double x = 0.5, y = 0.5, yaw = u(rng);
    for (int t = 0; t < steps; ++t) {
      Eigen::VectorXd a(12);
      for (int k = 0; k < 12; ++k) a[k] = u(rng);
      const Eigen::VectorXd s = rotationState(q, x, y, yaw);
      q = 0.5 * q + 0.5 * a;
      yaw += 0.05 * a[0];
      x += 0.002 * a[1];
      const Eigen::VectorXd n = rotationState(q, x, y, yaw);
      const Eigen::VectorXf sf = s.cast<float>(), af = a.cast<float>(), nf = n.cast<float>();
      d.add(e, t, sf.data(), af.data(), nf.data());
    }
  }
  return d;
}

// An XHAND forward model over the 12 joints (as trainer_node writes from ~rotate's hand transitions).
learn::InternalModel jointHandModel(Setting setting = Setting::kSequential, int state_dim = 12) {
  learn::ModelInfo hi;
  hi.kind = learn::ModelKind::kForward;
  hi.hand = "xhand";
  hi.setting = setting;
  hi.state_dim = state_dim;
  hi.action_dim = 12;
  hi.hidden = {32, 32};
  hi.state_mean.assign(state_dim, 0.0f);
  hi.state_std.assign(state_dim, 0.5f);
  hi.provenance = {{"state", "joints"}};
  torch::manual_seed(5);
  return learn::InternalModel(hi, learn::Mlp(hi.inputs(), hi.hidden, hi.outputs()));
}

learn::InHandTrainConfig quick(InHandMethod m, int epochs = 2) {
  learn::InHandTrainConfig c = learn::defaultInHandTrainConfig(m);
  c.epochs = epochs;
  c.horizon = std::min(c.horizon, 3);
  return c;
}

}  // namespace

TEST(RotationTask, StateAnglesAndTargets) {
  Eigen::VectorXd q = Eigen::VectorXd::LinSpaced(12, 0, 1.1);
  const Eigen::VectorXd s = rotationState(q, 0.4, 0.6, 2.5);
  ASSERT_EQ(s.size(), kRotationStateDim);
  EXPECT_EQ(s.head(12), q);
  EXPECT_DOUBLE_EQ(s[12], 0.4);
  EXPECT_DOUBLE_EQ(s[13], 0.6);
  EXPECT_NEAR(rotationStateYaw(s), 2.5, 1e-12);
  EXPECT_NEAR(rotationStateYaw(rotationState(q, 0, 0, -3.0)), -3.0, 1e-12);
  expectError([&] { rotationState(q.head(11), 0, 0, 0); }, "12");
  expectError([&] { rotationState(q, NAN, 0, 0); }, "not finite");
  expectError([&] { rotationStateYaw(q); }, "16");
  // wrapped differences
  EXPECT_NEAR(angleDifference(3.1, -3.1), 6.2 - 2 * M_PI, 1e-12);
  EXPECT_NEAR(angleDifference(-3.1, 3.1), 2 * M_PI - 6.2, 1e-12);
  EXPECT_NEAR(angleDifference(0.3, 0.1), 0.2, 1e-12);
  EXPECT_NEAR(angleDifference(M_PI, -M_PI), 0.0, 1e-12);
  EXPECT_GT(angleDifference(M_PI, 0), 0);  // (-pi, pi]: pi itself stays
  // targets: [0, 180) degrees, finite
  EXPECT_NO_THROW(checkRotationTarget(0));
  EXPECT_NO_THROW(checkRotationTarget(M_PI / 2));
  for (double bad : {-0.01, M_PI, 4.0, double(NAN), double(INFINITY)}) expectError([&] { checkRotationTarget(bad); }, "[0, 180)");
  EXPECT_NEAR(kRotationSuccessRad, 3 * M_PI / 180, 1e-15);
}

// The planner's gate before every plan (planner_node ~rotate): a lost tag, a pose past
// its age, a bad stamp or a non-finite pose are never planned from.
TEST(RotationTask, OnlyAVisibleFreshFinitePoseIsPlannedFrom) {
  const double nan = std::nan("");
  EXPECT_EQ(trackedStateProblem(true, 0.05, 0.3, 0.5, 0.5, 0.1), "");
  EXPECT_EQ(trackedStateProblem(true, 0.3, 0.3, 0.5, 0.5, 0.1), "") << "at the stated age: still planned from";
  EXPECT_EQ(trackedStateProblem(true, -0.01, 0.3, 0.5, 0.5, 0.1), "") << "lockstep: an image taken after the state";
  EXPECT_EQ(trackedStateProblem(false, 0.05, 0.3, 0.5, 0.5, 0.1), "the tag is not visible");
  const std::string old = trackedStateProblem(true, 0.45, 0.3, 0.5, 0.5, 0.1);
  EXPECT_NE(old.find("0.45 s old"), std::string::npos) << old;
  EXPECT_NE(old.find("~rotate_max_pose_age 0.3 s"), std::string::npos) << old;
  EXPECT_NE(trackedStateProblem(true, 1e9, 0.3, 0.5, 0.5, 0.1).find("old"), std::string::npos);
  EXPECT_NE(trackedStateProblem(true, nan, 0.3, 0.5, 0.5, 0.1).find("age is not finite"), std::string::npos);
  EXPECT_EQ(trackedStateProblem(true, 0.05, 0.3, nan, 0.5, 0.1), "the object state is not finite");
  EXPECT_EQ(trackedStateProblem(true, 0.05, 0.3, 0.5, INFINITY, 0.1), "the object state is not finite");
  EXPECT_EQ(trackedStateProblem(true, 0.05, 0.3, 0.5, 0.5, nan), "the object state is not finite");
  EXPECT_EQ(trackedStateProblem(false, nan, 0.3, nan, nan, nan), "the tag is not visible") << "the first reason";
}

TEST(RotationTask, GroundTruthRotationIsAboutTheObjectsOwnAxis) {
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity();
  a.linear() = (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(-0.7, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();  // a tilted, turned object
  a.translation() << 0.1, -0.2, 0.3;
  Eigen::Isometry3d b = a;
  b.linear() = a.linear() * Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  b.translation() += Eigen::Vector3d(0.01, 0, 0);  // moving does not count
  EXPECT_NEAR(rotationAboutOwnZ(a, b), 0.5, 1e-12);
  EXPECT_NEAR(rotationAboutOwnZ(b, a), -0.5, 1e-12);
  EXPECT_NEAR(rotationAboutOwnZ(a, a), 0.0, 1e-12);
}

TEST(RotationTask, LayoutsSayWhereEachPartIs) {
  const InHandLayout& m = inhandLayout("myohand");
  EXPECT_EQ(m.stateDim(), 21);
  EXPECT_EQ(m.hand_dim, 15);
  EXPECT_EQ(m.action_dim, 39);
  EXPECT_EQ(m.orientation_begin, kInHandObjectAxis);
  const InHandLayout& x = inhandLayout("xhand");
  EXPECT_EQ(x.stateDim(), kRotationStateDim);
  EXPECT_EQ(x.hand_dim, kRotationHandDim);
  EXPECT_EQ(x.action_dim, 12);
  EXPECT_EQ(x.hand_state, "joints");
  EXPECT_EQ(x.position_begin + x.position_dim, x.orientation_begin);
  EXPECT_EQ(x.orientation_begin + x.orientation_dim, x.stateDim());
  expectError([] { inhandLayout("allegro"); }, "myohand, xhand");
}

TEST(RotationLearn, XhandHandModelsOfAnotherKindAndOtherDataAreRefused) {
  auto refused = [](const learn::InternalModel& h, const std::string& words) {
    expectError([&] { learn::InHandLearner(InHandMethod::kOurs, "rotate_cube", {32}, &h, quick(InHandMethod::kOurs), 50, "xhand"); },
                words);
  };
  refused(jointHandModel(Setting::kQuasiStatic), "quasi-static");
  refused(jointHandModel(Setting::kSequential, 15), "joint positions");  // a fingertip model
  // a MyoHand model for an XHAND learner
  learn::ModelInfo mi = jointHandModel().info();
  mi.hand = "myohand";
  refused(learn::InternalModel(mi, learn::Mlp(mi.inputs(), mi.hidden, mi.outputs())), "'myohand'");
  // MyoHand in-hand data (21 + 39) and XHAND reach data (15 fingertips) for an XHAND learner
  learn::InternalModel hand = jointHandModel();
  learn::InHandLearner l(InHandMethod::kOurs, "rotate_cube", {32}, &hand, quick(InHandMethod::kOurs), 50, "xhand");
  TransitionSet myo;
  myo.hand = "myohand";
  myo.state_dim = 21;
  myo.action_dim = 39;
  std::vector<float> s(21, 0.f), a(39, 0.f);
  for (int t = 0; t < 20; ++t) myo.add(t / 10, t % 10, s.data(), a.data(), s.data());
  expectError([&] { l.train(myo); }, "this model is for 'xhand'");
  TransitionSet reach;
  reach.hand = "xhand";
  reach.state_dim = 15;
  reach.action_dim = 12;
  std::vector<float> r(15, 0.f), ra(12, 0.f);
  for (int t = 0; t < 20; ++t) reach.add(t / 10, t % 10, r.data(), ra.data(), r.data());
  expectError([&] { l.train(reach); }, "not in-hand data");
}

TEST(RotationLearn, OursLearnsTheObjectWithTheJointHandModelFrozenAndPlansWithIt) {
  learn::InternalModel hand = jointHandModel();
  std::vector<torch::Tensor> before;
  for (const auto& p : hand.net()->parameters()) before.push_back(p.detach().clone());
  learn::InHandLearner l(InHandMethod::kOurs, "rotate_cube", {64, 64}, &hand, quick(InHandMethod::kOurs, 4), 50,
                         "xhand");
  EXPECT_EQ(l.info().state_dim, 16);
  EXPECT_EQ(l.info().action_dim, 12);
  EXPECT_EQ(l.info().hand, "xhand");
  const TransitionSet data = xhandData(30, 30, 1);
  const auto first = l.train(data);
  const auto second = l.train(data);
  EXPECT_LT(second.validation_loss, first.validation_loss);
  // the factorized net's copy of the hand model stays as pretrained
  auto frozen = l.net()->hand->parameters();
  for (size_t i = 0; i < frozen.size(); ++i) EXPECT_TRUE(torch::equal(frozen[i], before[i])) << "layer " << i;
  const std::string file = scratch("rotate_cube.modex");
  l.saveModel(file);
  auto model = std::make_shared<learn::LearnedInHandModel>(learn::loadLearnedInHandModel(file));
  EXPECT_EQ(model->info.hand, "xhand");
  EXPECT_EQ(model->info.task, "rotate_cube");
  EXPECT_EQ(model->info.frames_per_step, 50);
  // the planner's fast rollout is the network's own prediction, at any thread count
  const torch::Tensor start = torch::from_blob(const_cast<float*>(data.states.data()), {16}).clone();
  torch::manual_seed(2);
  const torch::Tensor actions = torch::rand({23, 5, 12}) * 2 - 1;
  torch::Tensor s = start.reshape({1, -1}).expand({23, 16}).contiguous();
  std::vector<torch::Tensor> ref;
  for (int t = 0; t < 5; ++t) ref.push_back(s = model->predictNext(s, actions.select(1, t)));
  const torch::Tensor want = torch::stack(ref, 1);
  for (int threads : {1, 2}) {
    plan::InHandDynamics dyn(model, threads);
    EXPECT_EQ(dyn.stateDim(), 16);
    torch::Tensor traj;
    dyn.rollout(start, actions, &traj);
    EXPECT_TRUE(torch::allclose(traj, want, 1e-4, 1e-5)) << "threads " << threads << ": max diff "
                                                          << (traj - want).abs().max().item<double>();
  }
  // MPC with the rotation cost: bounded, finite joint targets; wrong states refused
  plan::PlannerConfig cfg = plan::inhandPlannerConfig();
  cfg.samples = 64;
  plan::InHandMpc mpc(model, cfg);
  const Eigen::VectorXd st = Eigen::Map<const Eigen::VectorXf>(data.states.data(), 16).cast<double>();
  plan::RotationCost cost(rotationStateYaw(st) + 0.5, st[12], st[13]);
  const Eigen::VectorXd a = mpc.act(st, cost);
  ASSERT_EQ(a.size(), 12);
  EXPECT_TRUE(a.allFinite());
  EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0);
  Eigen::VectorXd bad = st;
  bad[14] = NAN;
  EXPECT_THROW(mpc.act(bad, cost), Error);
  EXPECT_THROW(mpc.act(st.head(15), cost), Error);
}

TEST(RotationPlan, CostRewardsTurningToTheGoalAndPenalisesPushingTheObjectOut) {
  const double goal = 0.8, g = 0.98;
  plan::RotationCost cost(goal, 0.5, 0.5);
  torch::Tensor traj = torch::zeros({3, 2, 16});
  traj.slice(2, 12, 14).fill_(0.5f);
  auto yaw = [&](int i, double y, double r) {  // (cos, sin) scaled by r: a model's output need not be on the circle
    traj.select(0, i).select(1, 14).fill_(static_cast<float>(r * std::cos(y)));
    traj.select(0, i).select(1, 15).fill_(static_cast<float>(r * std::sin(y)));
  };
  yaw(0, goal, 1.3);    // at the goal
  yaw(1, goal - M_PI / 2, 1.0);  // 90 degrees short
  yaw(2, goal, 1.0);
  traj.select(0, 2).select(1, 12).fill_(0.7f);  // at the goal, pushed 0.2 of the image away
  const torch::Tensor c = cost.evaluate(traj, torch::zeros({3, 2, 12}));
  EXPECT_NEAR(c[0].item<double>(), 0.0, 1e-5);
  EXPECT_NEAR(c[1].item<double>(), 1.0 * (1 + g), 1e-5);
  EXPECT_NEAR(c[2].item<double>(), (2.0 * 0.2 + 5.0) * (1 + g), 1e-4);
  RotationCostConfig bad;
  bad.gamma = 0;
  expectError([&] { plan::RotationCost(goal, 0.5, 0.5, bad); }, "gamma");
  expectError([&] { plan::RotationCost(NAN, 0.5, 0.5); }, "not finite");
}

// ~rotate_orientation_term angle / rotate-sim --orientation-term angle: the yaw error costs
// |error| in rad, whatever the scale of the predicted (cos, sin), across the wrap at +-pi.
TEST(RotationPlan, TheAngleTermCostsTheYawErrorInRadians) {
  const double g = 0.98;
  RotationCostConfig cfg;
  cfg.orientation_term = orientationTermNamed("angle");
  EXPECT_STREQ(orientationTermName(cfg.orientation_term), "angle");
  EXPECT_STREQ(orientationTermName(orientationTermNamed("cosine")), "cosine");
  const double goal = 3.0;  // near +pi: a yaw of -3.0 is 0.28 rad away, not 6.0
  plan::RotationCost cost(goal, 0.5, 0.5, cfg);
  torch::Tensor traj = torch::zeros({4, 2, 16});
  traj.slice(2, 12, 14).fill_(0.5f);
  const double yaws[4] = {goal, goal - 0.05, -3.0, goal - M_PI / 2}, scales[4] = {1.3, 0.7, 1.0, 2.0};
  const double errors[4] = {0.0, 0.05, 2 * M_PI - 6.0, M_PI / 2};
  for (int i = 0; i < 4; ++i) {
    traj.select(0, i).select(1, 14).fill_(static_cast<float>(scales[i] * std::cos(yaws[i])));
    traj.select(0, i).select(1, 15).fill_(static_cast<float>(scales[i] * std::sin(yaws[i])));
  }
  const torch::Tensor c = cost.evaluate(traj, torch::zeros({4, 2, 12}));
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(c[i].item<double>(), errors[i] * (1 + g), 1e-4) << "yaw " << yaws[i];
  // 3 degrees off: the angle term costs 37 times the cosine's
  EXPECT_NEAR(c[1].item<double>() / (1 + g), 0.05, 1e-5);
  expectError([] { orientationTermNamed("quadratic"); }, "known: cosine, angle");
}

// SIM+CEM's keepTagInSight (rotate-sim --keep-tag-in-sight): a rollout step after which
// the camera could not see the tag reads as the object out of the image, so the cost
// counts it lost; without it, or with the tag in view, the states are the true ones.
TEST(RotationSimDynamics, AHiddenTagReadsAsLostOnlyWhenAsked) {
  ObjectScene scene("cube");
  scene.stepFrames(500);  // at rest in the palm
  plan::RotationSimDynamics sim(&scene, 10, 1);
  sim.setStart(scene.objectPose());
  const torch::Tensor hold = torch::zeros({2, 2, scene.actionDim()});  // the rest action, 2 samples x 2 steps
  auto u = [&](int sample, int step) {
    torch::Tensor traj;
    sim.rollout(torch::Tensor(), hold, &traj);
    return traj[sample][step][12].item<float>();
  };
  EXPECT_NEAR(u(0, 1), 0.5, 0.05);
  const Eigen::Vector3d eye(-0.005, 0.055, 0.40);  // the default camera's (render::Placement)
  sim.keepTagInSight(eye);
  EXPECT_NEAR(u(1, 1), 0.5, 0.05) << "the tag is in view at rest";
  Eigen::Isometry3d flipped = scene.objectPose();
  flipped.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix() * flipped.linear();
  ASSERT_TRUE(scene.setObjectPose(flipped));  // tag-down: the cube hides its own tag
  EXPECT_FALSE(scene.tagInSight(scene.mjdata(), eye));
  EXPECT_EQ(u(0, 0), 10.0f);
  EXPECT_EQ(u(1, 1), 10.0f);
}

namespace {
// A known XHAND system for the planner: the joints reach their targets in a step and the
// yaw turns 0.1 rad per unit of the first target; with uv_shift > 0 that target also pushes
// the object across the image (u grows by uv_shift |target| a step), as turning a real one does.
// Remembers the actions it was rolled out with.
class TurnByFirstTarget : public plan::Dynamics {
 public:
  explicit TurnByFirstTarget(double uv_shift = 0) : uv_shift(uv_shift) {}
  int stateDim() const override { return kRotationStateDim; }
  int actionDim() const override { return kRotationHandDim; }
  void rollout(const torch::Tensor& start, const torch::Tensor& actions, torch::Tensor* traj) override {
    seen = actions.clone();
    const int64_t n = actions.size(0), h = actions.size(1);
    *traj = torch::empty({n, h, kRotationStateDim});
    for (int64_t i = 0; i < n; ++i) {
      double yaw = std::atan2(start[15].item<double>(), start[14].item<double>()), u = start[12].item<double>();
      for (int64_t t = 0; t < h; ++t) {
        traj->select(0, i).select(0, t).slice(0, 0, 12).copy_(actions[i][t]);
        yaw += 0.1 * actions[i][t][0].item<double>();
        u += uv_shift * std::abs(actions[i][t][0].item<double>());
        traj->select(0, i).select(0, t)[12] = u;
        traj->select(0, i).select(0, t)[13] = 0.5;
        traj->select(0, i).select(0, t)[14] = std::cos(yaw);
        traj->select(0, i).select(0, t)[15] = std::sin(yaw);
      }
    }
  }
  double uv_shift;
  torch::Tensor seen;
};

// The yaw after `steps` MPC steps towards `target` rad on TurnByFirstTarget(uv_shift).
double turnedBy(OrientationTerm term, double target, double uv_shift, int steps, std::uint64_t seed = 0) {
  plan::PlannerConfig cfg = plan::inhandPlannerConfig();
  cfg.samples = 200;
  cfg.seed = seed;
  plan::InHandMpc mpc(std::make_unique<TurnByFirstTarget>(uv_shift), cfg);
  RotationCostConfig cost_cfg;
  cost_cfg.orientation_term = term;
  plan::RotationCost cost(target, 0.5, 0.5, cost_cfg);
  double yaw = 0, u = 0.5;
  for (int step = 0; step < steps; ++step) {
    const Eigen::VectorXd a = mpc.act(rotationState(Eigen::VectorXd::Zero(12), u, 0.5, yaw), cost);
    yaw += 0.1 * a[0];
    u += uv_shift * std::abs(a[0]);
  }
  return yaw;
}
}  // namespace

// Why the angle term exists: when turning also shifts the object in the image (the position
// term's cost), 1 - cos of a small error is too flat to pay for the turn, and the planner
// stops 4-6 degrees short; |error| turns it to within the paper's 3 degrees. Measured over
// planner seeds 0-5: the angle term ends 0.002-0.006 rad off, the cosine term 0.071-0.109.
TEST(RotationPlan, TheAngleTermTurnsToASmallTargetThatTheCosineTermLeaves) {
  const double target = 0.15;  // 8.6 degrees, the size of the cube's small targets
  const double by_angle = turnedBy(OrientationTerm::kAngle, target, 0.03, 15);
  const double by_cosine = turnedBy(OrientationTerm::kCosine, target, 0.03, 15);
  std::printf("[ angle    ] towards %.3f rad in 15 steps: angle term %.3f (|error| %.3f < %.3f), cosine term %.3f\n",
              target, by_angle, std::abs(by_angle - target), kRotationSuccessRad, by_cosine);
  EXPECT_LT(std::abs(by_angle - target), kRotationSuccessRad);
  EXPECT_GT(std::abs(by_cosine - target), kRotationSuccessRad) << "the cosine term reached it too: the test's system no longer shows the flat minimum";
}

// ~rotate_max_action_change / rotate-sim --max-action-change: every rolled-out and every
// executed action is within the limit of the one before it (the first of the last executed,
// zero at an episode's start), and the planner still turns the object the way the model says.
TEST(RotationPlan, SmoothPlansMoveEachJointTargetAtMostTheLimitAStep) {
  auto owned = std::make_unique<TurnByFirstTarget>();
  TurnByFirstTarget* system = owned.get();
  plan::PlannerConfig cfg = plan::inhandPlannerConfig();
  cfg.samples = 64;
  cfg.warm_start = true;
  plan::InHandMpc mpc(std::move(owned), cfg);
  constexpr double kLimit = 0.25;
  mpc.limitActionChange(kLimit);
  EXPECT_DOUBLE_EQ(mpc.maxActionChange(), kLimit);
  Eigen::VectorXd state = rotationState(Eigen::VectorXd::Zero(12), 0.5, 0.5, 0.0);
  plan::RotationCost cost(0.6, 0.5, 0.5);
  mpc.resetEpisode();
  Eigen::VectorXd last = Eigen::VectorXd::Zero(12);
  double yaw = 0;
  for (int step = 0; step < 5; ++step) {
    const Eigen::VectorXd a = mpc.act(state, cost);
    ASSERT_EQ(a.size(), 12);
    EXPECT_LE((a - last).cwiseAbs().maxCoeff(), kLimit + 1e-5) << "executed step " << step;
    EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0);
    // every sample the planner rolled out in its last iteration, step by step
    const torch::Tensor seen = system->seen;
    const torch::Tensor last_t = torch::from_blob(Eigen::VectorXf(last.cast<float>()).data(), {12}).clone();
    EXPECT_LE((seen.select(1, 0) - last_t).abs().max().item<double>(), kLimit + 1e-5) << "step " << step;
    EXPECT_LE((seen.slice(1, 1) - seen.slice(1, 0, -1)).abs().max().item<double>(), kLimit + 1e-5);
    yaw += 0.1 * a[0];
    state = rotationState(a, 0.5, 0.5, yaw);
    last = a;
  }
  // the model turns the yaw with the first target: the plan raises it step by step
  std::printf("[ smooth   ] the first target after 5 steps of at most %.2f: %.3f (> %.2f; at most %.2f)\n", kLimit,
              last[0], 2 * kLimit, 5 * kLimit);
  EXPECT_GT(last[0], 2 * kLimit) << "after 5 steps of at most " << kLimit;
  // a new episode starts again from the rest pose's action (zero)
  mpc.resetEpisode();
  EXPECT_LE(mpc.act(rotationState(Eigen::VectorXd::Zero(12), 0.5, 0.5, 0.0), cost).cwiseAbs().maxCoeff(),
            kLimit + 1e-5);
  expectError([&] { mpc.limitActionChange(0); }, "(0, 2]");
  expectError([&] { mpc.limitActionChange(2.5); }, "(0, 2]");
}
