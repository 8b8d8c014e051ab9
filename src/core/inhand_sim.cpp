#include "modex/core/inhand_sim.h"

#include <algorithm>
#include <cmath>

#include "modex/core/action_map.h"
#include "modex/core/error.h"
#include "modex/core/input_checks.h"

namespace modex {

namespace {

Eigen::Vector3d vec3(const double* p) { return Eigen::Vector3d(p[0], p[1], p[2]); }
Eigen::Quaterniond quat(const double* q) { return Eigen::Quaterniond(q[0], q[1], q[2], q[3]); }

}  // namespace

InHandSim::InHandSim(const std::string& task, std::uint64_t seed, const std::string& variant, InHandOptions options,
                     const std::string& root)
    : env_(task, options, root), root_(root) {
  std::string why;
  if (!reset(seed, variant, nullptr, &why)) throw Error(why);
}

void InHandSim::bindIds() {
  const mjModel* m = env_.model().mj();
  if (m == bound_) return;
  joint_names_.clear();
  joint_ids_.clear();
  // The hand's joints are every joint but the object's: the same names, in the
  // same order, as the plain MyoHand's model and URDF.
  for (int j = 0; j < m->njnt; ++j) {
    if (j == env_.model().object_joint) continue;
    joint_names_.push_back(mj_id2name(m, mjOBJ_JOINT, j));
    joint_ids_.push_back(j);
  }
  hand_body_ = mj_name2id(m, mjOBJ_BODY, description().hand_frame.c_str());
  if (hand_body_ < 0) throw Error("in-hand scene: no body named '" + description().hand_frame + "' for hand_frame");
  bound_ = m;
}

bool InHandSim::setAction(const Eigen::VectorXd& action, std::string* reason) {
  if (!checkHandAction(action, description(), reason)) return false;
  action_ = action.cwiseMax(-1.0).cwiseMin(1.0);
  return true;
}

bool InHandSim::reset(std::uint64_t seed, const std::string& variant, const Eigen::Vector4d* goal,
                      std::string* reason) {
  // Everything is checked before the episode is touched.
  if (goal && !checkUnitQuaternion(*goal, reason)) return false;
  if (!variant.empty()) {
    const auto known = env_.task().variantNames();
    if (std::find(known.begin(), known.end(), variant) == known.end()) {
      // quoted and cut: a request's text may be long or binary
      std::string list;
      for (const auto& n : known) list += (list.empty() ? "" : ", ") + n;
      if (reason) {
        *reason = "unknown object variant " + quotedValue(variant) + " for in-hand task '" + env_.task().name +
                  "' (known: " + list + ")";
      }
      return false;
    }
  }
  try {
    env_.reset(seed, variant);
  } catch (const Error& e) {
    if (reason) *reason = e.what();
    return false;
  }
  if (goal) env_.setGoal(*goal);
  bindIds();
  action_ = Eigen::VectorXd::Zero(actionDim());
  return true;
}

bool InHandSim::setGoal(const Eigen::Vector4d& q, std::string* reason) { return env_.setGoal(q, reason); }

std::string InHandSim::endReason() const {
  if (!env_.done()) return "";
  const InHandOutcome o = env_.outcome();
  if (o.dropped) {
    return "the object was dropped at step " + std::to_string(env_.steps()) + " (" +
           std::to_string(o.position_error) + " m from eps_ball, the limit is " +
           std::to_string(env_.options().drop_distance_m) + " m)";
  }
  return std::to_string(env_.options().max_steps) + " steps reached";
}

bool InHandSim::step(std::string* reason) {
  if (env_.done()) {
    if (reason) *reason = "the in-hand episode has ended (" + endReason() + "): call reset to start a new one";
    return false;
  }
  env_.step(action_);  // the held action is valid, so only an ended episode could throw, checked above
  return true;
}

HandSnapshot InHandSim::snapshot() const {
  const mjModel* m = env_.model().mj();
  const mjData* d = env_.mjdata();
  HandSnapshot s;
  s.time = d->time;
  const double* p0 = d->xpos + 3 * hand_body_;
  const double* r = d->xmat + 9 * hand_body_;  // row-major: the columns are the hand frame's axes in the world
  const auto& sites = env_.model().fingertip_sites;
  s.fingertips.resize(3 * static_cast<Eigen::Index>(sites.size()));
  for (size_t k = 0; k < sites.size(); ++k) {
    const double* p = d->site_xpos + 3 * sites[k];
    const double w[3] = {p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]};
    for (int i = 0; i < 3; ++i) s.fingertips[3 * k + i] = r[i] * w[0] + r[3 + i] * w[1] + r[6 + i] * w[2];
  }
  const auto n = static_cast<Eigen::Index>(joint_ids_.size());
  s.joint_positions.resize(n);
  s.joint_velocities.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    s.joint_positions[j] = d->qpos[m->jnt_qposadr[joint_ids_[j]]];
    s.joint_velocities[j] = d->qvel[m->jnt_dofadr[joint_ids_[j]]];
  }
  s.action = action_;
  return s;
}

InHandPoses InHandSim::poses() const {
  const InHandModel& im = env_.model();
  const mjData* d = env_.mjdata();
  InHandPoses p;
  p.object_position = vec3(d->xpos + 3 * im.object_body);
  p.object_orientation = quat(d->xquat + 4 * im.object_body).normalized();
  p.object_axis = p.object_orientation * Eigen::Vector3d::UnitZ();
  p.goal_position = env_.goalPosition();
  const Eigen::Vector4d g = env_.goalQuaternion();
  p.goal_orientation = Eigen::Quaterniond(g[0], g[1], g[2], g[3]).normalized();
  p.goal_axis = env_.goalAxis();
  p.marker_position = vec3(d->xpos + 3 * im.target_body);
  return p;
}

Eigen::Isometry3d InHandSim::handFrame() const {
  const mjData* d = env_.mjdata();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = quat(d->xquat + 4 * hand_body_).normalized().toRotationMatrix();
  t.translation() = vec3(d->xpos + 3 * hand_body_);
  return t;
}

}  // namespace modex
