// In-hand reorientation scenes and environment (issue 14): the generated
// objects have the reference's sizes, an object rests on the relaxed palm,
// success/drop/reward are the paper's, resets are reproducible, bad input is
// refused with its reason.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <set>

#include "modex/core/error.h"
#include "modex/core/inhand.h"

using namespace modex;

namespace {

struct Expected {
  const char* name;
  int type;
  double size[3];
};
// inhand.md section 2 (MyoSuite's 8-object table and target2's cube).
const Expected kEight[] = {
    {"ellipsoid_small", mjGEOM_ELLIPSOID, {0.011, 0.025, 0.025}}, {"ellipsoid_large", mjGEOM_ELLIPSOID, {0.019, 0.04, 0.04}},
    {"box_small", mjGEOM_BOX, {0.017, 0.017, 0.017}},             {"box_large", mjGEOM_BOX, {0.023, 0.023, 0.023}},
    {"capsule_small", mjGEOM_CAPSULE, {0.013, 0.025, 0}},         {"capsule_large", mjGEOM_CAPSULE, {0.019, 0.04, 0}},
    {"cylinder_small", mjGEOM_CYLINDER, {0.013, 0.025, 0}},       {"cylinder_large", mjGEOM_CYLINDER, {0.019, 0.04, 0}},
};

// inhand.md: the 100-object ranges per type and dimension.
struct Range {
  const char* type;
  std::vector<std::pair<double, double>> dims;
};
const Range kHundred[] = {
    {"ellipsoid", {{0.0086, 0.0284}, {0.0256, 0.0446}, {0.0261, 0.0449}}},
    {"box", {{0.0154, 0.0247}, {0.0154, 0.0247}, {0.0154, 0.0247}}},
    {"capsule", {{0.0125, 0.0213}, {0.0218, 0.0491}}},
    {"cylinder", {{0.011, 0.0213}, {0.0204, 0.044}}},
};

double volume(const InHandVariant& v) {
  const auto& s = v.size;
  if (v.type == "box") return 8 * s[0] * s[1] * s[2];
  if (v.type == "ellipsoid") return 4.0 / 3 * M_PI * s[0] * s[1] * s[2];
  if (v.type == "cylinder") return M_PI * s[0] * s[0] * 2 * s[1];
  return M_PI * s[0] * s[0] * 2 * s[1] + 4.0 / 3 * M_PI * std::pow(s[0], 3);
}

// The smallest and largest object of each type among the 100.
std::vector<std::string> hundredExtremes() {
  const InHandTask& t = inhandTable().task("reorient100");
  std::vector<std::string> out;
  for (const char* type : {"ellipsoid", "box", "capsule", "cylinder"}) {
    const InHandVariant *lo = nullptr, *hi = nullptr;
    for (const auto& v : t.variants) {
      if (v.type != type) continue;
      if (!lo || volume(v) < volume(*lo)) lo = &v;
      if (!hi || volume(v) > volume(*hi)) hi = &v;
    }
    out.push_back(lo->name);
    out.push_back(hi->name);
  }
  return out;
}

InHandOptions authors() {
  InHandOptions o;
  o.randomise_object_pose = false;
  return o;
}

Eigen::VectorXd handMadeState(const Eigen::Vector3d& pos, const Eigen::Vector3d& axis) {
  Eigen::VectorXd s = Eigen::VectorXd::Zero(kInHandStateDim);
  s.segment<3>(kInHandObjectPos) = pos;
  s.segment<3>(kInHandObjectAxis) = axis;
  return s;
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(InHandScenes, EightObjectsAndTarget2HaveTheReferenceSizesMassAndCondim) {
  for (const Expected& e : kEight) {
    const auto m = InHandModel::load("reorient8", e.name);
    const mjModel* mm = m->mj();
    EXPECT_EQ(mm->geom_type[m->object_geom], e.type) << e.name;
    const int n = e.type == mjGEOM_CAPSULE || e.type == mjGEOM_CYLINDER ? 2 : 3;
    for (int i = 0; i < n; ++i) EXPECT_NEAR(mm->geom_size[3 * m->object_geom + i], e.size[i], 1e-9) << e.name << " " << i;
    EXPECT_NEAR(mm->body_mass[m->object_body], 1.2, 1e-9) << e.name;
    EXPECT_EQ(mm->geom_condim[m->object_geom], 4) << e.name;
    // the goal marker is the same shape and touches nothing
    const int target_geom = mj_name2id(mm, mjOBJ_GEOM, "target");
    EXPECT_EQ(mm->geom_type[target_geom], e.type);
    EXPECT_EQ(mm->geom_contype[target_geom] | mm->geom_conaffinity[target_geom], 0);
    EXPECT_EQ(mm->nu, 39);
  }
  const auto cube = InHandModel::load("target2", "box");
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(cube->mj()->geom_size[3 * cube->object_geom + i], 0.023, 1e-9);
  EXPECT_NEAR(cube->mj()->body_mass[cube->object_body], 1.2, 1e-9);
  EXPECT_EQ(inhandTable().task("target2").variants.size(), 1u);
}

TEST(InHandScenes, EachVariantIsCompiledWithItsOwnInertiaAndBoundingRadius) {
  const auto small = InHandModel::load("reorient8", "capsule_small");
  const auto large = InHandModel::load("reorient8", "capsule_large");
  // MuJoCo's bounding radius of a capsule is r + half length: contacts are culled by it
  EXPECT_NEAR(small->mj()->geom_rbound[small->object_geom], 0.013 + 0.025, 1e-9);
  EXPECT_NEAR(large->mj()->geom_rbound[large->object_geom], 0.019 + 0.04, 1e-9);
  EXPECT_GT(large->mj()->body_inertia[3 * large->object_body], 2 * small->mj()->body_inertia[3 * small->object_body]);
  EXPECT_EQ(InHandModel::load("reorient8", "capsule_small"), small) << "a second load is served from the cache";
}

TEST(InHandScenes, HundredObjectsAre25PerTypeInsideTheRangesCoveringThem) {
  const InHandTask& t = inhandTable().task("reorient100");
  ASSERT_EQ(t.variants.size(), 100u);
  for (const Range& r : kHundred) {
    int count = 0;
    std::vector<double> lo(r.dims.size(), 1), hi(r.dims.size(), 0);
    for (const auto& v : t.variants) {
      if (v.type != r.type) continue;
      ++count;
      ASSERT_EQ(v.size.size(), r.dims.size()) << v.name;
      for (size_t d = 0; d < r.dims.size(); ++d) {
        EXPECT_GE(v.size[d], r.dims[d].first - 1e-9) << v.name;
        EXPECT_LE(v.size[d], r.dims[d].second + 1e-9) << v.name;
        lo[d] = std::min(lo[d], v.size[d]);
        hi[d] = std::max(hi[d], v.size[d]);
      }
    }
    EXPECT_EQ(count, 25) << r.type;
    for (size_t d = 0; d < r.dims.size(); ++d) {  // the lattice spans each range end to end
      EXPECT_NEAR(lo[d], r.dims[d].first, 1e-9) << r.type << " dim " << d;
      EXPECT_NEAR(hi[d], r.dims[d].second, 1e-9) << r.type << " dim " << d;
    }
  }
  for (const auto& name : hundredExtremes()) {
    const auto m = InHandModel::load("reorient100", name);
    const InHandVariant& v = m->variant();
    for (size_t i = 0; i < v.size.size(); ++i) EXPECT_NEAR(m->mj()->geom_size[3 * m->object_geom + i], v.size[i], 1e-9);
    EXPECT_EQ(m->mj()->geom_condim[m->object_geom], 3) << name;
    EXPECT_NEAR(m->mj()->body_mass[m->object_body], 1.2, 1e-9) << name;
  }
}

// One second with the muscles relaxed (action -1: activation 0.0005), from the
// settled start: the object must neither creep, jitter nor sink into the palm.
TEST(InHandScenes, AnObjectAtRestOnTheRelaxedPalmStaysForEveryTypeAtItsExtremeSizes) {
  std::vector<std::pair<std::string, std::string>> cases = {{"target2", "box"}};
  for (const Expected& e : kEight) cases.push_back({"reorient8", e.name});
  for (const auto& n : hundredExtremes()) cases.push_back({"reorient100", n});
  InHandOptions o = authors();
  o.max_steps = 100;
  for (const auto& [task, variant] : cases) {
    InHandEnv env(task, o);
    env.reset(1, variant);
    const auto& m = env.model();
    const double min_half = *std::min_element(m.variant().size.begin(), m.variant().size.end());
    const Eigen::Vector3d start = env.state().segment<3>(kInHandObjectPos);
    Eigen::Vector3d prev = start;
    double max_step = 0, min_height = 1;
    const Eigen::VectorXd relaxed = -Eigen::VectorXd::Ones(env.actionDim());
    for (int k = 0; k < 100; ++k) {
      const InHandStep s = env.step(relaxed);
      const Eigen::Vector3d p = s.state.segment<3>(kInHandObjectPos);
      max_step = std::max(max_step, (p - prev).norm());
      prev = p;
      min_height = std::min(min_height, (p - m.palmCentre()).dot(m.palmNormal()));
      ASSERT_FALSE(s.outcome.dropped) << task << "/" << variant << " step " << k;
    }
    EXPECT_LT((prev - start).norm(), 0.003) << task << "/" << variant << " crept";
    EXPECT_LT(max_step, 0.0005) << task << "/" << variant << " jittered (per 10 ms step)";
    // its centre stays above the palm by most of its smallest half size: no tunnelling
    EXPECT_GT(min_height, 0.7 * min_half) << task << "/" << variant;
    EXPECT_EQ(env.instabilityCount(), 0) << task << "/" << variant;
    EXPECT_LT(m.settleSpeed(), 0.004) << task << "/" << variant;
  }
}

TEST(InHandTask, SuccessAndDropAreThePapersOnHandMadeStates) {
  const Eigen::Vector3d goal_pos(0.1, 0.2, 0.3), goal_axis(0, 0, 1);
  const double angle_in = std::acos(0.96), angle_out = std::acos(0.94);
  auto tilted = [](double a) { return Eigen::Vector3d(std::sin(a), 0, std::cos(a)); };
  // cos above 0.95 and within 7.5 cm: solved
  InHandOutcome o = evaluateInHand(handMadeState(goal_pos + Eigen::Vector3d(0.07, 0, 0), tilted(angle_in)), goal_pos, goal_axis);
  EXPECT_TRUE(o.solved);
  EXPECT_FALSE(o.dropped);
  EXPECT_NEAR(o.cos, 0.96, 1e-12);
  EXPECT_NEAR(o.position_error, 0.07, 1e-12);
  EXPECT_NEAR(o.reward, -0.07 + 0.96, 1e-12);
  // cos below 0.95: not solved
  o = evaluateInHand(handMadeState(goal_pos, tilted(angle_out)), goal_pos, goal_axis);
  EXPECT_FALSE(o.solved);
  EXPECT_NEAR(o.reward, 0.94, 1e-12);
  // beyond 7.5 cm: dropped, not solved even when aligned, and the drop penalty
  o = evaluateInHand(handMadeState(goal_pos + Eigen::Vector3d(0, 0.076, 0), goal_axis), goal_pos, goal_axis);
  EXPECT_TRUE(o.dropped);
  EXPECT_FALSE(o.solved);
  EXPECT_NEAR(o.reward, -0.076 + 1 - 5, 1e-12);
  // the authors' scaled axis gives the same cosine
  o = evaluateInHand(handMadeState(goal_pos, 1.3 * tilted(angle_in)), goal_pos, goal_axis);
  EXPECT_NEAR(o.cos, 0.96, 1e-12);
  // a non-finite state is a drop, never a success
  o = evaluateInHand(handMadeState(Eigen::Vector3d(NAN, 0, 0), goal_axis), goal_pos, goal_axis);
  EXPECT_TRUE(o.dropped);
  EXPECT_FALSE(o.solved);
}

TEST(InHandTask, TheEnvironmentSteps5FramesFor50StepsAndEndsOnADrop) {
  InHandEnv env("reorient8", authors());
  env.reset(3, "box_small");
  EXPECT_EQ(env.state().size(), kInHandStateDim);
  EXPECT_EQ(env.actionDim(), 39);
  // the state carries the fingertips and the object as the simulation has them
  const Eigen::VectorXd s0 = env.state();
  const mjData* d = env.mjdata();
  const int th = env.model().fingertip_sites[0];
  EXPECT_NEAR(s0[0], d->site_xpos[3 * th], 1e-12);
  EXPECT_NEAR(s0.segment<3>(kInHandObjectAxis).norm(), 1.0, 1e-9);
  // the project's MyoHand action map
  Eigen::VectorXd a = Eigen::VectorXd::Zero(39);
  a[0] = 1;
  InHandStep s = env.step(a);
  EXPECT_NEAR(d->time, 0.01, 1e-9);
  EXPECT_NEAR(d->ctrl[env.model().actuators[0]], 1.0 / (1.0 + std::exp(-2.5)), 1e-12);
  EXPECT_NEAR(d->ctrl[env.model().actuators[1]], 1.0 / (1.0 + std::exp(2.5)), 1e-12);
  for (int k = 1; k < 50; ++k) {
    ASSERT_FALSE(s.done) << k;
    s = env.step(-Eigen::VectorXd::Ones(39));
  }
  EXPECT_TRUE(s.done);
  EXPECT_EQ(env.steps(), 50);
  EXPECT_NE(errorOf([&] { env.step(a); }).find("reset first"), std::string::npos);

  // a drop ends the episode at once
  env.reset(3, "box_small");
  const int qa = env.model().mj()->jnt_qposadr[env.model().object_joint];
  env.mjdata()->qpos[qa + 2] -= 0.2;
  s = env.step(-Eigen::VectorXd::Ones(39));
  EXPECT_TRUE(s.outcome.dropped);
  EXPECT_TRUE(s.done);
  EXPECT_EQ(env.steps(), 1);
  EXPECT_NEAR(s.outcome.reward, -s.outcome.position_error + s.outcome.cos - 5, 1e-12);
}

TEST(InHandTask, TheGoalPositionIs5mmBelowTheStartAndTheAuthorsAxisIsScaled) {
  InHandEnv env("reorient8", authors());
  env.reset(0, "capsule_large");
  const Eigen::Vector3d start = env.model().startObjectPosition();
  EXPECT_NEAR((env.goalPosition() - (start - Eigen::Vector3d(0, 0, 0.005))).norm(), 0, 1e-9);
  EXPECT_NEAR(env.outcome().position_error, 0.005, 1e-9);
  InHandOptions o = authors();
  o.axis = InHandAxis::kAuthorsScaled;
  InHandEnv scaled("reorient8", o);
  scaled.reset(0, "capsule_large");
  // (top - bot) / 0.07 with the markers at +-1.3 half lengths
  EXPECT_NEAR(scaled.state().segment<3>(kInHandObjectAxis).norm(), 2 * 1.3 * 0.04 / 0.07, 1e-9);
  EXPECT_NEAR(scaled.outcome().cos, env.outcome().cos, 1e-9);
}

// The authors' start: MyoSuite's orientation (the z axis (sin 1.27, 0, cos 1.27)),
// the object clear of the hand (nothing penetrates), falling onto the palm, not off it.
TEST(InHandTask, TheAuthorsStartIsMyoSuitesOrientationClearOfThePalm) {
  InHandOptions o = authors();
  o.start = InHandOptions::Start::kAuthors;
  InHandEnv env("reorient8", o);
  for (const Expected& e : kEight) {
    const Eigen::VectorXd s = env.reset(1, e.name);
    const Eigen::Vector3d axis = s.segment<3>(kInHandObjectAxis);
    EXPECT_NEAR((axis - Eigen::Vector3d(std::sin(1.27), 0, std::cos(1.27))).norm(), 0, 1e-6) << e.name;  // the MJCF's digits
    const mjData* d = env.mjdata();
    const int geom = env.model().object_geom;
    for (int c = 0; c < d->ncon; ++c) {
      if (d->contact[c].geom1 == geom || d->contact[c].geom2 == geom) {
        EXPECT_GT(d->contact[c].dist, -1e-4) << e.name << " starts inside the hand";
      }
    }
    EXPECT_GT((s.segment<3>(kInHandObjectPos) - env.model().startObjectPosition()).dot(env.model().palmNormal()), 0)
        << e.name << " starts below its settled place";
    InHandStep st;
    for (int t = 0; t < 10; ++t) st = env.step(Eigen::VectorXd::Zero(39));
    EXPECT_FALSE(st.outcome.dropped) << e.name << " falls off the relaxed hand within 0.1 s";
  }
}

TEST(InHandTask, ResetIsDeterministicForASeedAndRandomisesAsThePaperSays) {
  InHandEnv a("reorient8"), b("reorient8");
  const Eigen::VectorXd sa = a.reset(42), sb = b.reset(42);
  EXPECT_EQ(a.variant(), b.variant());
  EXPECT_EQ(sa, sb);
  EXPECT_EQ(a.goalQuaternion(), b.goalQuaternion());
  // the same episode step by step
  const Eigen::VectorXd act = Eigen::VectorXd::Constant(39, 0.3);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(a.step(act).state, b.step(act).state);

  // goals: MyoSuite's euler (x in [-1, 1], y in [-0.8, 1.2], z 0) with R = Rx Ry Rz
  std::set<std::string> variants;
  for (std::uint64_t seed = 0; seed < 40; ++seed) {
    a.reset(seed);
    variants.insert(a.variant());
    const Eigen::Vector3d g = a.goalAxis();
    // Rx(x) Ry(y) z = (sin y, -sin x cos y, cos x cos y)
    const double y = std::asin(std::clamp(g.x(), -1.0, 1.0));
    const double x = std::atan2(-g.y(), g.z());
    EXPECT_GE(x, -1 - 1e-9);
    EXPECT_LE(x, 1 + 1e-9);
    EXPECT_GE(y, -0.8 - 1e-9);
    EXPECT_LE(y, 1.2 + 1e-9);
    const Eigen::Vector4d q = a.goalQuaternion();
    EXPECT_NEAR((q - eulerXYZToQuaternion(x, y, 0)).norm(), 0, 1e-9);
  }
  EXPECT_GE(variants.size(), 6u) << "the variant is drawn from all 8";

  // the paper: the object's pose is perturbed per episode (a few mm, a small turn);
  // the authors' option leaves it at the settled start
  InHandEnv paper("reorient8"), plain("reorient8", authors());
  double max_shift = 0;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    const Eigen::Vector3d p = paper.reset(seed, "box_large").segment<3>(kInHandObjectPos);
    const Eigen::Vector3d q = plain.reset(seed, "box_large").segment<3>(kInHandObjectPos);
    EXPECT_NEAR((q - plain.model().startObjectPosition()).norm(), 0, 1e-12);
    max_shift = std::max(max_shift, (p - q).norm());
    EXPECT_LE((p - q).norm(), std::sqrt(2) * 0.005 + 1e-9);
  }
  EXPECT_GT(max_shift, 0.001);

  // target2: a quarter turn about z either way
  InHandEnv t2("target2");
  std::set<int> signs;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    t2.reset(seed);
    const Eigen::Vector4d q = t2.goalQuaternion();
    EXPECT_NEAR(std::abs(q[3]), std::sqrt(0.5), 1e-12);
    EXPECT_NEAR(q[0], std::sqrt(0.5), 1e-12);
    signs.insert(q[3] > 0 ? 1 : -1);
  }
  EXPECT_EQ(signs.size(), 2u);
}

TEST(InHandBadInput, UnknownTaskOrVariantIsRefusedListingTheKnownOnes) {
  const std::string task = errorOf([] { InHandEnv env("reorient9"); });
  EXPECT_NE(task.find("unknown in-hand task 'reorient9'"), std::string::npos) << task;
  for (const char* known : {"target2", "reorient8", "reorient100"}) EXPECT_NE(task.find(known), std::string::npos) << task;
  InHandEnv env("reorient8");
  const Eigen::VectorXd before = env.reset(5, "box_small");
  const std::string variant = errorOf([&] { env.reset(6, "sphere_small"); });
  EXPECT_NE(variant.find("unknown object variant 'sphere_small'"), std::string::npos) << variant;
  for (const Expected& e : kEight) EXPECT_NE(variant.find(e.name), std::string::npos) << variant;
  EXPECT_EQ(env.state(), before) << "a refused reset changes nothing";
  EXPECT_NE(errorOf([] { InHandModel::load("target2", "ellipsoid_small"); }).find("known: box"), std::string::npos);
}

TEST(InHandBadInput, ANonUnitOrNonFiniteGoalIsRefusedAndNothingChanges) {
  InHandEnv env("reorient8");
  env.reset(2);
  const Eigen::Vector4d goal = env.goalQuaternion();
  std::string why;
  EXPECT_FALSE(env.setGoal(Eigen::Vector4d(1, 1, 0, 0), &why));
  EXPECT_NE(why.find("not a unit quaternion"), std::string::npos) << why;
  EXPECT_FALSE(env.setGoal(Eigen::Vector4d(NAN, 0, 0, 0), &why));
  EXPECT_NE(why.find("non-finite"), std::string::npos) << why;
  EXPECT_FALSE(env.setGoal(Eigen::Vector4d(INFINITY, 0, 0, 0), &why));
  EXPECT_FALSE(env.setGoal(Eigen::Vector4d::Zero(), &why));
  EXPECT_EQ(env.goalQuaternion(), goal);
  // a unit goal is taken, and the marker turns with it
  const Eigen::Vector4d q = eulerXYZToQuaternion(0.3, -0.2, 0);
  ASSERT_TRUE(env.setGoal(q, &why)) << why;
  EXPECT_EQ(env.goalQuaternion(), q);
  const int mocap = env.model().target_mocap;
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(env.mjdata()->mocap_quat[4 * mocap + i], q[i], 1e-12);
  const double* r = env.mjdata()->xmat + 9 * env.model().target_body;
  EXPECT_NEAR((Eigen::Vector3d(r[2], r[5], r[8]) - env.goalAxis()).norm(), 0, 1e-9);
}

TEST(InHandBadInput, AWrongOrNonFiniteActionIsRefusedAndNothingIsSimulated) {
  InHandEnv env("reorient8");
  env.reset(4);
  const double t = env.mjdata()->time;
  EXPECT_NE(errorOf([&] { env.step(Eigen::VectorXd::Zero(38)); }).find("38 values, expected 39"), std::string::npos);
  Eigen::VectorXd a = Eigen::VectorXd::Zero(39);
  a[7] = NAN;
  EXPECT_NE(errorOf([&] { env.step(a); }).find("action[7] (PQ) is not finite"), std::string::npos);
  EXPECT_EQ(env.mjdata()->time, t);
  EXPECT_EQ(env.steps(), 0);
}
