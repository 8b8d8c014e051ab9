#include "modex/core/rotation_task.h"

#include <cmath>
#include <cstdio>

#include "modex/core/error.h"
#include "modex/core/input_checks.h"

namespace modex {

namespace {
constexpr double kPi = 3.14159265358979323846;

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}
}  // namespace

Eigen::VectorXd rotationState(const Eigen::VectorXd& joints, double u, double v, double yaw) {
  if (joints.size() != kRotationHandDim) {
    throw Error("rotation state: " + std::to_string(joints.size()) + " joint positions, the XHAND has 12");
  }
  if (!joints.allFinite() || !std::isfinite(u) || !std::isfinite(v) || !std::isfinite(yaw)) {
    throw Error("rotation state: a joint position or the object's u, v, yaw is not finite");
  }
  Eigen::VectorXd s(kRotationStateDim);
  s << joints, u, v, std::cos(yaw), std::sin(yaw);
  return s;
}

double rotationStateYaw(const Eigen::VectorXd& state) {
  if (state.size() != kRotationStateDim) {
    throw Error("rotation state has " + std::to_string(state.size()) + " values, expected 16");
  }
  return std::atan2(state[15], state[14]);
}

double angleDifference(double a, double b) {
  double d = std::remainder(a - b, 2 * kPi);  // [-pi, pi]
  if (d <= -kPi) d += 2 * kPi;
  return d;
}

double rotationAboutOwnZ(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  const Eigen::Matrix3d r = from.linear().transpose() * to.linear();
  return std::atan2(r(1, 0), r(0, 0));
}

void checkRotationTarget(double rotation_rad) {
  if (!std::isfinite(rotation_rad) || rotation_rad < 0 || rotation_rad >= kPi) {
    throw Error("rotation target is " + num(rotation_rad) + " rad (" + num(rotation_rad * 180 / kPi) +
                " degrees): expected a finite angle in [0, 180) degrees");
  }
}

void RotationCostConfig::validate() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw Error("rotation cost: " + what);
  };
  require(std::isfinite(gamma) && gamma > 0 && gamma <= 1, "gamma must be in (0, 1]");
  require(std::isfinite(orientation_weight) && orientation_weight > 0, "orientation_weight must be > 0");
  require(std::isfinite(position_weight) && position_weight >= 0, "position_weight must be >= 0");
  require(std::isfinite(drop_weight) && drop_weight >= 0, "drop_weight must be >= 0");
  require(std::isfinite(drop_distance) && drop_distance > 0, "drop_distance must be > 0");
}

OrientationTerm orientationTermNamed(const std::string& name) {
  if (name == "cosine") return OrientationTerm::kCosine;
  if (name == "angle") return OrientationTerm::kAngle;
  throw Error("rotation cost: unknown orientation term " + quotedValue(name) + " (known: cosine, angle)");
}

const char* orientationTermName(OrientationTerm term) {
  return term == OrientationTerm::kAngle ? "angle" : "cosine";
}

std::string trackedStateProblem(bool visible, double age_s, double max_age_s, double u, double v, double yaw) {
  auto text = [](double x) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3g", x);
    return std::string(b);
  };
  if (!visible) return "the tag is not visible";
  if (!std::isfinite(age_s)) return "the object state's age is not finite (a bad stamp)";
  if (age_s > max_age_s) {
    return "the object state is " + text(age_s) + " s old (over ~rotate_max_pose_age " + text(max_age_s) + " s)";
  }
  if (!std::isfinite(u) || !std::isfinite(v) || !std::isfinite(yaw)) return "the object state is not finite";
  return "";
}

}  // namespace modex
