// The paper's real-world in-hand task: the XHAND turns an object about its own
// z axis (the tag's normal) by a target angle in [0, 90] degrees, success within
// 3 degrees. The state is what a real setup measures: the hand's 12 joint
// positions and the tag tracker's (u, v, yaw), yaw stored as cos, sin so that a
// learned model never sees the wrap at +-pi (inhand_layout.h, "xhand").
// ROS-free; shared by the planner's ~rotate, the rehearsal and their tests.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

namespace modex {

constexpr int kRotationHandDim = 12, kRotationStateDim = 16;
constexpr double kRotationSuccessRad = 3.0 * 3.14159265358979323846 / 180.0;  // the paper's 3 degrees

// [joints (12), u, v, cos yaw, sin yaw]; modex::Error naming what is wrong for
// another number of joints or a non-finite value.
Eigen::VectorXd rotationState(const Eigen::VectorXd& joints, double u, double v, double yaw);
// The yaw of a rotation state (atan2 of its cos, sin); Error for another size.
double rotationStateYaw(const Eigen::VectorXd& state);
// a - b wrapped into (-pi, pi].
double angleDifference(double a, double b);

// Ground truth for evaluation: how far the object turned about its own z axis
// from pose `from` to pose `to` (world frame), rad in (-pi, pi]: the yaw of
// from^-1 * to, the tracker's yaw convention (about the tag's normal).
double rotationAboutOwnZ(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);

// A rotation request: turn by `rotation` rad (the paper: [0, 90] degrees; accepted
// [0, 180) degrees) from the yaw at the start. Refused (modex::Error naming the
// value and the range) when not finite or outside [0, pi).
void checkRotationTarget(double rotation_rad);

// Whether a tracked object state may be planned from: "" when it may, otherwise why
// not (the planner then holds, sends nothing, and says this): the tag not visible,
// the pose older than `max_age_s` (a stale pose is never acted on), or a non-finite
// pose or age. `age_s`: the state's age when the plan would start (real time: now
// minus its stamp; lockstep: the hand state's stamp minus its stamp).
std::string trackedStateProblem(bool visible, double age_s, double max_age_s, double u, double v, double yaw);

// How the rotation cost scores the yaw error e = yaw_t - goal: kCosine, 1 - cos e (the
// simulated task's reward, flat near the goal: 5 degrees off costs 0.004), or kAngle,
// |e| in rad (as steep at 3 degrees as at 60: the small targets are worth turning to).
enum class OrientationTerm { kCosine, kAngle };
// "cosine" / "angle"; modex::Error naming the known ones for anything else.
OrientationTerm orientationTermNamed(const std::string& name);
const char* orientationTermName(OrientationTerm term);

// Cost weights of the rotation planner: sum_t gamma^t [w_r term(yaw_t - goal)
// + w_p |uv_t - uv_0| + w_d 1(|uv_t - uv_0| > drop_distance)]: turn the object,
// keep it where it was in the image (in the hand), never push it out.
struct RotationCostConfig {
  double gamma = 0.98;
  double orientation_weight = 1.0, position_weight = 2.0, drop_weight = 5.0;
  double drop_distance = 0.15;  // of the image width/height: ~6 cm at the default camera's 0.4 m
  OrientationTerm orientation_term = OrientationTerm::kCosine;
  void validate() const;        // modex::Error naming the field
};

}  // namespace modex
