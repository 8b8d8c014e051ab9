// Random exploration of an XHAND object scene recorded from the simulator's ground
// truth, in the paper's object state or in richer ones: the offline question of
// docs/real_inhand.md, "does the paper's state (joints, u, v, yaw) hold what a model
// needs to predict how the fingers turn the object?", asked without camera, tracker
// or ROS (`modex eval rotate-predict`). ROS-free.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>

#include "modex/core/dataset.h"
#include "modex/core/object_scene.h"

namespace modex {

// The paper's rotation state of a true pose, as the default camera above the palm would
// measure it: u, v = 0.5 + the object's world x, y shift since `start` in image fractions
// (f 615 px at 0.40 m: 2.40 widths, 3.20 heights a metre), yaw = start_yaw + its turn about
// its own z since `start`. What the planner's SIM+CEM and the ground-truth exploration record.
Eigen::VectorXd rotationStateOfPose(const Eigen::VectorXd& joints, const Eigen::Isometry3d& start,
                                    const Eigen::Isometry3d& pose, double start_yaw = 0);

// What the object part of a state holds (the layouts of inhand_layout.h):
//   paper: u, v, cos yaw, sin yaw as RotationSimDynamics computes them from the true
//          pose (the tracker's quantities, without its noise)              -> "xhand"
//   tilt:  + the object's z axis' world x, y (how far and which way it leans) -> "xhand_tilt"
//   full:  + its height change (m), linear (m/s) and angular (rad/s) velocity and the
//          12 joints' velocities: the simulator's state, all a model could know -> "xhand_full"
enum class RotationObjectState { kPaper, kTilt, kFull };
// "paper" | "tilt" | "full"; anything else: modex::Error listing them.
RotationObjectState parseRotationObjectState(const std::string& name);
std::string rotationObjectStateName(RotationObjectState s);
// The in-hand layout (inhand_layout.h) its transitions are recorded under.
std::string rotationObjectStateLayout(RotationObjectState s);

// The exploration's next joint targets (planner_node's ~rotate_explore): "uniform" draws
// new ones every step (the authors' random data); "hold" keeps each draw 2-6 steps, so a
// finger pushes for longer than one 0.1 s step; "walk" moves them by a random step of
// 0.25 * scale, a random walk that sweeps the fingers through their range. All within
// [-scale, scale]; `hold` counts the steps the current draw has left.
Eigen::VectorXd rotationExplorationAction(const std::string& mode, const Eigen::VectorXd& last, double scale, int* hold,
                                          std::mt19937_64& rng);
bool isRotationExploreMode(const std::string& mode);  // uniform, hold, walk

struct RotationExploration {
  int episodes = 240;  // the rehearsal's 20 minutes: 240 x 50 steps of 0.1 s
  int steps = 50;
  std::uint64_t seed = 0;
  std::string mode = "uniform";  // rotationExplorationAction's
};

// The rehearsal's random exploration (rotate_service.cpp): each episode from the
// scene's rest, its joint targets (rotationExplorationAction, e.mode) within a scale
// drawn in [0.1, 1], one 0.1 s step (50 frames) each. An episode ends after the step that
// moved the object more than 40 mm from its start or tipped it past 60 degrees (the
// object is out of the hand; that transition is kept). Episode ids from 0, steps from 0.
// Errors: modex::Error for episodes or steps < 1 or an unknown mode.
TransitionSet exploreObjectScene(ObjectScene& scene, RotationObjectState state, const RotationExploration& e);

}  // namespace modex
