#include "modex/core/rotation_data.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "modex/core/error.h"
#include "modex/core/inhand_layout.h"
#include "modex/core/rotation_task.h"

namespace modex {

namespace {
constexpr int kFramesPerStep = 50;  // 0.1 s: the XHAND's 10 Hz
constexpr double kOutOfHandM = 0.040, kTippedRad = 60 * M_PI / 180;

// The state of `scene` now, measured from the episode's start pose (rotationStateOfPose).
Eigen::VectorXd stateNow(const ObjectScene& scene, RotationObjectState kind, const Eigen::Isometry3d& start) {
  const HandSnapshot hand = scene.snapshot();
  const Eigen::Isometry3d pose = scene.objectPose();
  const Eigen::Vector3d shift = pose.translation() - start.translation();
  const Eigen::VectorXd paper = rotationStateOfPose(hand.joint_positions, start, pose);
  if (kind == RotationObjectState::kPaper) return paper;
  const Eigen::Vector3d axis = pose.linear().col(2);
  Eigen::VectorXd s(inhandLayout(rotationObjectStateLayout(kind)).stateDim());
  if (kind == RotationObjectState::kTilt) {
    s << paper, axis.x(), axis.y();
    return s;
  }
  s << paper, axis.x(), axis.y(), shift.z(), scene.objectLinearVelocity(), scene.objectAngularVelocity(),
      hand.joint_velocities;
  return s;
}
}  // namespace

Eigen::VectorXd rotationExplorationAction(const std::string& mode, const Eigen::VectorXd& last, double scale, int* hold,
                                          std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::VectorXd a = last;
  if (mode == "walk") {
    for (int k = 0; k < a.size(); ++k) a[k] = std::clamp(a[k] + 0.25 * scale * uniform(rng), -scale, scale);
    return a;
  }
  if (mode == "hold" && *hold > 0) {
    --*hold;
    return a;
  }
  for (int k = 0; k < a.size(); ++k) a[k] = scale * uniform(rng);
  if (mode == "hold") *hold = std::uniform_int_distribution<int>(1, 5)(rng);
  return a;
}

bool isRotationExploreMode(const std::string& mode) { return mode == "uniform" || mode == "hold" || mode == "walk"; }

Eigen::VectorXd rotationStateOfPose(const Eigen::VectorXd& joints, const Eigen::Isometry3d& start,
                                    const Eigen::Isometry3d& pose, double start_yaw) {
  const Eigen::Vector3d shift = pose.translation() - start.translation();
  return rotationState(joints, 0.5 + 2.40 * shift.x(), 0.5 + 3.20 * shift.y(),
                       start_yaw + rotationAboutOwnZ(start, pose));
}

RotationObjectState parseRotationObjectState(const std::string& name) {
  if (name == "paper") return RotationObjectState::kPaper;
  if (name == "tilt") return RotationObjectState::kTilt;
  if (name == "full") return RotationObjectState::kFull;
  throw Error("unknown object state '" + name + "' (known: paper, tilt, full)");
}

std::string rotationObjectStateName(RotationObjectState s) {
  return s == RotationObjectState::kPaper ? "paper" : s == RotationObjectState::kTilt ? "tilt" : "full";
}

std::string rotationObjectStateLayout(RotationObjectState s) {
  return s == RotationObjectState::kPaper ? "xhand" : s == RotationObjectState::kTilt ? "xhand_tilt" : "xhand_full";
}

TransitionSet exploreObjectScene(ObjectScene& scene, RotationObjectState kind, const RotationExploration& e) {
  if (e.episodes < 1 || e.steps < 1) throw Error("rotation exploration: episodes and steps must be >= 1");
  if (!isRotationExploreMode(e.mode)) {
    throw Error("rotation exploration: mode '" + e.mode + "' (expected uniform, hold or walk)");
  }
  const InHandLayout& layout = inhandLayout(rotationObjectStateLayout(kind));
  TransitionSet data;
  data.hand = layout.hand;
  data.setting = Setting::kSequential;
  data.state_dim = layout.stateDim();
  data.action_dim = layout.action_dim;
  data.reserve(static_cast<size_t>(e.episodes) * e.steps);
  std::mt19937_64 rng(e.seed);
  Eigen::VectorXd action(layout.action_dim);
  for (int ep = 0; ep < e.episodes; ++ep) {
    scene.reset(e.seed + static_cast<std::uint64_t>(ep));
    scene.stepFrames(kFramesPerStep);  // settled, as rotate-sim starts
    const Eigen::Isometry3d start = scene.objectPose();
    const double scale = std::uniform_real_distribution<double>(0.1, 1.0)(rng);
    action.setZero();  // the rest pose's, as the rehearsal's episodes start
    int hold = 0;
    Eigen::VectorXf s = stateNow(scene, kind, start).cast<float>();
    for (int t = 0; t < e.steps; ++t) {
      action = rotationExplorationAction(e.mode, action, scale, &hold, rng);
      scene.setAction(action);
      scene.stepFrames(kFramesPerStep);
      const Eigen::VectorXf next = stateNow(scene, kind, start).cast<float>();
      const Eigen::VectorXf a = action.cast<float>();
      data.add(ep, t, s.data(), a.data(), next.data());
      s = next;
      const Eigen::Isometry3d pose = scene.objectPose();
      const double tip = std::acos(std::clamp(pose.linear().col(2).dot(start.linear().col(2)), -1.0, 1.0));
      if ((pose.translation() - start.translation()).norm() > kOutOfHandM || tip > kTippedRad) break;
    }
  }
  return data;
}

}  // namespace modex
