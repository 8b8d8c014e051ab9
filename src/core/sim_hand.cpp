#include "modex/core/sim_hand.h"

#include <algorithm>
#include <cmath>
#include <mutex>

#include "modex/core/action_map.h"
#include "modex/core/error.h"

namespace modex {

namespace {

// MuJoCo's default error handler exits the process; a node must not die
// because of a bad model file, so errors become exceptions.
void throwingMujocoError(const char* msg) { throw Error(std::string("MuJoCo: ") + msg); }

void installMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] { mju_user_error = throwingMujocoError; });
}

}  // namespace

std::shared_ptr<const SimModel> SimModel::load(const HandDescription& d) {
  installMujocoHandlers();
  std::shared_ptr<SimModel> m(new SimModel());
  m->description_ = d;
  char error[1000] = "";
  m->model_ = mj_loadXML(d.mjcf_path.c_str(), nullptr, error, sizeof(error));
  if (!m->model_) throw Error("cannot load MuJoCo model " + d.mjcf_path + ": " + error);
  const mjModel* mm = m->model_;
  const std::string where = d.mjcf_path + " (hand '" + d.name + "', " + d.yaml_path + ")";

  if (mm->nu != d.action_dim) {
    throw Error(where + ": the model has " + std::to_string(mm->nu) + " actuators, the YAML says dims.action " +
                std::to_string(d.action_dim));
  }
  // A free joint is an object in the hand's scene (models/xhand/scene_*.xml), not one of the hand's joints.
  int hand_joints = 0;
  for (int j = 0; j < mm->njnt; ++j) hand_joints += mm->jnt_type[j] != mjJNT_FREE;
  if (hand_joints != d.joint_dim) {
    throw Error(where + ": the model has " + std::to_string(hand_joints) + " joints, the YAML says dims.joints " +
                std::to_string(d.joint_dim));
  }
  for (const auto& name : d.actuators) {
    const int id = mj_name2id(mm, mjOBJ_ACTUATOR, name.c_str());
    if (id < 0) throw Error(where + ": no actuator named '" + name + "'");
    m->actuator_ids_.push_back(id);
  }
  for (const auto& name : d.fingertips) {
    const int id = mj_name2id(mm, mjOBJ_SITE, name.c_str());
    if (id < 0) throw Error(where + ": no fingertip site named '" + name + "'");
    m->site_ids_.push_back(id);
  }
  m->hand_body_ = mj_name2id(mm, mjOBJ_BODY, d.hand_frame.c_str());
  if (m->hand_body_ < 0) throw Error(where + ": no body named '" + d.hand_frame + "' for hand_frame");
  for (int j = 0; j < mm->njnt; ++j) {
    if (mm->jnt_type[j] == mjJNT_FREE) continue;
    m->joint_names_.push_back(mj_id2name(mm, mjOBJ_JOINT, j));
    m->joint_qpos_.push_back(mm->jnt_qposadr[j]);
  }
  return m;
}

SimModel::~SimModel() {
  if (model_) mj_deleteModel(model_);
}

SimHand::SimHand(std::shared_ptr<const SimModel> model) : model_(std::move(model)) {
  data_ = mj_makeData(model_->mj());
  if (!data_) throw Error("MuJoCo: cannot allocate mjData for hand '" + description().name + "'");
  faults_.assign(actionDim(), FaultKind::kNone);
  fault_scale_.assign(actionDim(), 1.0);
  reset(0);
}

SimHand::~SimHand() {
  if (data_) mj_deleteData(data_);
}

void SimHand::reset(std::uint64_t seed) {
  const mjModel* m = model_->mj();
  mj_resetData(m, data_);
  for (int j = 0; j < m->njnt; ++j) {
    if (!m->jnt_limited[j]) continue;
    double& q = data_->qpos[m->jnt_qposadr[j]];
    q = std::clamp(q, m->jnt_range[2 * j], m->jnt_range[2 * j + 1]);
  }
  action_ = Eigen::VectorXd::Zero(actionDim());
  applyControls();
  mj_forward(m, data_);
  rng_.seed(seed);
}

bool SimHand::setAction(const Eigen::VectorXd& action, std::string* reason) {
  if (!checkHandAction(action, description(), reason)) return false;
  action_ = action.cwiseMax(-1.0).cwiseMin(1.0);
  applyControls();
  return true;
}

void SimHand::applyControls() {
  const mjModel* m = model_->mj();
  const auto& ids = model_->actuatorIds();
  for (int i = 0; i < actionDim(); ++i) {
    const int id = ids[i];
    const double lo = m->actuator_ctrlrange[2 * id], hi = m->actuator_ctrlrange[2 * id + 1];
    double ctrl = actionToControl(description().action_map, action_[i], lo, hi);
    if (faults_[i] == FaultKind::kBroken) ctrl = 0.0;
    if (faults_[i] == FaultKind::kFatigue) ctrl *= fault_scale_[i];
    data_->ctrl[id] = m->actuator_ctrllimited[id] ? std::clamp(ctrl, lo, hi) : ctrl;
  }
}

void SimHand::stepFrames(int frames) {
  const mjModel* m = model_->mj();
  for (int f = 0; f < frames; ++f) mj_step(m, data_);
}

void SimHand::fingertips(Eigen::VectorXd* out) const {
  out->resize(stateDim());
  const int hb = model_->handBodyId();
  const double* p0 = data_->xpos + 3 * hb;
  const double* r = data_->xmat + 9 * hb;  // row-major, columns are the hand's axes in world
  const auto& sites = model_->fingertipSiteIds();
  for (size_t k = 0; k < sites.size(); ++k) {
    const double* p = data_->site_xpos + 3 * sites[k];
    const double d[3] = {p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]};
    for (int i = 0; i < 3; ++i) (*out)[3 * k + i] = r[i] * d[0] + r[3 + i] * d[1] + r[6 + i] * d[2];
  }
}

Eigen::VectorXd SimHand::fingertips() const {
  Eigen::VectorXd out;
  fingertips(&out);
  return out;
}

HandSnapshot SimHand::snapshot() const {
  const mjModel* m = model_->mj();
  HandSnapshot s;
  s.time = data_->time;
  fingertips(&s.fingertips);
  const int n = static_cast<int>(model_->jointNames().size());
  s.joint_positions.resize(n);
  s.joint_velocities.resize(n);
  for (int j = 0, k = 0; j < m->njnt; ++j) {
    if (m->jnt_type[j] == mjJNT_FREE) continue;  // an object's, not the hand's
    s.joint_positions[k] = data_->qpos[m->jnt_qposadr[j]];
    s.joint_velocities[k++] = data_->qvel[m->jnt_dofadr[j]];
  }
  s.action = action_;
  return s;
}

Eigen::VectorXd SimHand::randomAction() {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::VectorXd a(actionDim());
  for (int i = 0; i < a.size(); ++i) a[i] = uniform(rng_);
  return a;
}

void SimHand::setFault(int actuator, FaultKind kind, double scale) {
  if (actuator < 0 || actuator >= actionDim()) {
    throw Error("actuator index " + std::to_string(actuator) + " out of range [0, " + std::to_string(actionDim()) +
                ") for hand '" + description().name + "'");
  }
  if (kind == FaultKind::kFatigue && !(scale >= 0.0 && scale <= 1.0)) {
    throw Error("fatigue scale must be in [0, 1], got " + std::to_string(scale));
  }
  faults_[actuator] = kind;
  fault_scale_[actuator] = kind == FaultKind::kFatigue ? scale : 1.0;
  applyControls();
}

void SimHand::clearFaults() {
  std::fill(faults_.begin(), faults_.end(), FaultKind::kNone);
  std::fill(fault_scale_.begin(), fault_scale_.end(), 1.0);
  applyControls();
}

}  // namespace modex
