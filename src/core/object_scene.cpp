#include "modex/core/object_scene.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>

#include "modex/core/action_map.h"
#include "modex/core/error.h"
#include "modex/core/rotation_task.h"

namespace modex {
namespace fs = std::filesystem;

std::vector<std::string> objectSceneNames(const std::string& root) {
  std::vector<std::string> out;
  const fs::path dir = fs::path(root) / "models" / "xhand";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string f = e.path().filename().string();
    if (f.rfind("scene_", 0) == 0 && e.path().extension() == ".xml") out.push_back(f.substr(6, f.size() - 10));
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string objectScenePath(const std::string& object, const std::string& root) {
  const auto names = objectSceneNames(root);
  if (std::find(names.begin(), names.end(), object) == names.end()) {
    std::string known;
    for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
    throw Error("unknown object scene '" + object + "' (known: " + (known.empty() ? "none in " + root + "/models/xhand" : known) +
                ")");
  }
  return (fs::path(root) / "models" / "xhand" / ("scene_" + object + ".xml")).string();
}

ObjectScene::ObjectScene(const std::string& object, const std::string& root)
    : object_(object), path_(objectScenePath(object, root)), hand_(loadHand("xhand", root)) {
  SimModel::load(hand_);  // installs MuJoCo's throwing error handler; checks the hand's own model
  char error[1000] = "";
  model_ = mj_loadXML(path_.c_str(), nullptr, error, sizeof(error));
  if (!model_) throw Error("cannot load the object scene " + path_ + ": " + error);
  const auto fail = [&](const std::string& what) {
    mj_deleteModel(model_);
    model_ = nullptr;
    throw Error(path_ + ": " + what);
  };
  for (const auto& a : hand_.actuators) {
    const int id = mj_name2id(model_, mjOBJ_ACTUATOR, a.c_str());
    if (id < 0) fail("no actuator named '" + a + "'");
    actuators_.push_back(id);
  }
  for (const auto& s : hand_.fingertips) {
    const int id = mj_name2id(model_, mjOBJ_SITE, s.c_str());
    if (id < 0) fail("no fingertip site named '" + s + "'");
    tips_.push_back(id);
  }
  hand_body_ = mj_name2id(model_, mjOBJ_BODY, hand_.hand_frame.c_str());
  if (hand_body_ < 0) fail("no body named '" + hand_.hand_frame + "' for the hand frame");
  object_body_ = mj_name2id(model_, mjOBJ_BODY, "object");
  if (object_body_ < 0) fail("no body named 'object'");
  for (int j = 0; j < model_->njnt; ++j) {
    if (model_->jnt_type[j] == mjJNT_FREE) {
      if (model_->jnt_bodyid[j] != object_body_) fail("a free joint on a body other than 'object'");
      object_qpos_ = model_->jnt_qposadr[j];
      object_dof_ = model_->jnt_dofadr[j];
      continue;
    }
    joint_names_.push_back(mj_id2name(model_, mjOBJ_JOINT, j));
    joint_qpos_.push_back(model_->jnt_qposadr[j]);
    joint_dof_.push_back(model_->jnt_dofadr[j]);
  }
  if (object_qpos_ < 0) fail("the body 'object' has no free joint");
  // the tags it carries: a sticker geom and a site (the tag's frame: MuJoCo keeps a site's,
  // while it turns a mesh geom's to its principal axes) of one name, "object_tag" the top one
  for (int g = 0; g < model_->ngeom; ++g) {
    const char* n = mj_id2name(model_, mjOBJ_GEOM, g);
    const std::string name = n ? n : "";
    if (name.rfind("object_tag", 0) != 0) continue;
    const int site = mj_name2id(model_, mjOBJ_SITE, name.c_str());
    if (model_->geom_type[g] != mjGEOM_MESH || model_->geom_bodyid[g] != object_body_ || site < 0 ||
        model_->site_bodyid[site] != object_body_) {
      fail("the tag '" + name + "' must be a mesh geom and a site of that name on the body 'object'");
    }
    // a square sticker: its bounding radius is the half-diagonal
    tags_.push_back({g, site, model_->geom_rbound[g] / std::sqrt(2.0)});
  }
  if (mj_name2id(model_, mjOBJ_GEOM, "object_tag") < 0 || tags_.empty()) {
    fail("no tag sticker: a mesh geom 'object_tag' on the body 'object'");
  }
  if (static_cast<int>(joint_names_.size()) != hand_.joint_dim) {
    fail("the hand has " + std::to_string(joint_names_.size()) + " joints, the YAML says " + std::to_string(hand_.joint_dim));
  }
  data_ = mj_makeData(model_);
  if (!data_) fail("cannot allocate mjData");
  reset(0);
}

ObjectScene::~ObjectScene() {
  if (data_) mj_deleteData(data_);
  if (model_) mj_deleteModel(model_);
}

void ObjectScene::reset(std::uint64_t) {
  mj_resetData(model_, data_);
  for (int j = 0; j < model_->njnt; ++j) {
    if (!model_->jnt_limited[j]) continue;
    double& q = data_->qpos[model_->jnt_qposadr[j]];
    q = std::clamp(q, model_->jnt_range[2 * j], model_->jnt_range[2 * j + 1]);
  }
  action_ = Eigen::VectorXd::Zero(actionDim());
  applyControls();
  mj_forward(model_, data_);
}

bool ObjectScene::setAction(const Eigen::VectorXd& action, std::string* reason) {
  if (!checkHandAction(action, hand_, reason)) return false;
  action_ = action.cwiseMax(-1.0).cwiseMin(1.0);
  applyControls();
  return true;
}

void ObjectScene::applyControls() {
  for (int i = 0; i < actionDim(); ++i) {
    const int id = actuators_[i];
    const double lo = model_->actuator_ctrlrange[2 * id], hi = model_->actuator_ctrlrange[2 * id + 1];
    data_->ctrl[id] = std::clamp(actionToControl(hand_.action_map, action_[i], lo, hi), lo, hi);
  }
}

void ObjectScene::writeControls(const Eigen::VectorXd& action, mjData* d) const {
  for (int i = 0; i < actionDim(); ++i) {
    const int id = actuators_[i];
    const double lo = model_->actuator_ctrlrange[2 * id], hi = model_->actuator_ctrlrange[2 * id + 1];
    const double a = std::isfinite(action[i]) ? action[i] : 0.0;
    d->ctrl[id] = std::clamp(actionToControl(hand_.action_map, a, lo, hi), lo, hi);
  }
}

Eigen::VectorXd ObjectScene::jointPositionsOf(const mjData* d) const {
  Eigen::VectorXd q(joint_qpos_.size());
  for (size_t j = 0; j < joint_qpos_.size(); ++j) q[j] = d->qpos[joint_qpos_[j]];
  return q;
}

void ObjectScene::stepFrames(int frames) {
  for (int f = 0; f < frames; ++f) mj_step(model_, data_);
}

HandSnapshot ObjectScene::snapshot() const {
  HandSnapshot s;
  s.time = data_->time;
  const Eigen::Isometry3d h = handFrame();
  s.fingertips.resize(3 * tips_.size());
  for (size_t k = 0; k < tips_.size(); ++k) {
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3d>(data_->site_xpos + 3 * tips_[k]);
    s.fingertips.segment<3>(3 * k) = h.inverse() * p;
  }
  s.joint_positions.resize(joint_qpos_.size());
  s.joint_velocities.resize(joint_qpos_.size());
  for (size_t j = 0; j < joint_qpos_.size(); ++j) {
    s.joint_positions[j] = data_->qpos[joint_qpos_[j]];
    s.joint_velocities[j] = data_->qvel[joint_dof_[j]];
  }
  s.action = action_;
  return s;
}

namespace {
Eigen::Isometry3d bodyPose(const mjData* d, int body) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Map<const Eigen::Vector3d>(d->xpos + 3 * body);
  T.linear() = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(d->xmat + 9 * body);
  return T;
}
}  // namespace

Eigen::Isometry3d ObjectScene::handFrame() const { return bodyPose(data_, hand_body_); }
Eigen::Isometry3d ObjectScene::objectPose() const { return bodyPose(data_, object_body_); }
Eigen::Isometry3d ObjectScene::objectPoseOf(const mjData* d) const { return bodyPose(d, object_body_); }

bool ObjectScene::tagInSight(const mjData* d, const Eigen::Vector3d& eye) const {
  for (const Tag& t : tags_) {
    // the tag's frame from its site: z out of the printed face, x and y along its edges
    const Eigen::Matrix3d R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(d->site_xmat + 9 * t.site);
    const Eigen::Vector3d centre = Eigen::Map<const Eigen::Vector3d>(d->geom_xpos + 3 * t.geom);
    if (R.col(2).dot((eye - centre).normalized()) < std::cos(70.0 * M_PI / 180)) continue;
    // a 5 x 5 grid over the middle 70 % of the sticker (its black square is 80 %): the
    // rule that agreed best with the tracker (test_object_scene, 57 of 60 states with the top
    // tag alone, 55 with the cube's five; the whole black square 51, as the detector
    // survives a corner of its border covered)
    bool seen = true;
    for (int i = 0; i < 5 && seen; ++i) {
      for (int j = 0; j < 5 && seen; ++j) {
        const double x = 0.7 * t.half * (i - 2) / 2.0, y = 0.7 * t.half * (j - 2) / 2.0;
        const Eigen::Vector3d toward = centre + R.col(0) * x + R.col(1) * y - eye;
        int hit = -1;
        const mjtNum distance = mj_ray(model_, d, eye.data(), toward.data(), nullptr, 1, -1, &hit);
        // the vector's length is the distance to the point: the ray must meet the object at about 1
        seen = hit >= 0 && model_->geom_bodyid[hit] == object_body_ && distance >= 0.98;
      }
    }
    if (seen) return true;
  }
  return false;
}

// A free joint's qvel: linear velocity in the world frame, then angular velocity in the body frame.
Eigen::Vector3d ObjectScene::objectLinearVelocity() const {
  return Eigen::Map<const Eigen::Vector3d>(data_->qvel + object_dof_);
}
Eigen::Vector3d ObjectScene::objectAngularVelocity() const {
  return objectPose().linear() * Eigen::Map<const Eigen::Vector3d>(data_->qvel + object_dof_ + 3);
}

bool ObjectScene::setObjectPose(const Eigen::Isometry3d& T, std::string* reason) {
  if (!T.matrix().allFinite()) {
    if (reason) *reason = "the object pose is not finite";
    return false;
  }
  const Eigen::Quaterniond q(T.linear());
  double* qp = data_->qpos + object_qpos_;
  for (int i = 0; i < 3; ++i) qp[i] = T.translation()[i];
  qp[3] = q.w(), qp[4] = q.x(), qp[5] = q.y(), qp[6] = q.z();
  for (int i = 0; i < 6; ++i) data_->qvel[object_dof_ + i] = 0;
  mj_forward(model_, data_);
  return true;
}

RandomActionTurns randomActionTurns(ObjectScene& scene, int trials, int phases, double seconds, std::uint32_t seed) {
  if (trials < 1 || phases < 1 || !(seconds > 0 && seconds <= 10)) {
    throw Error("random action turns: trials and phases must be >= 1 and seconds in (0, 10]");
  }
  const int frames = std::max(1, static_cast<int>(std::lround(seconds / phases / scene.timestep())));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1, 1);
  RandomActionTurns out;
  for (int t = 0; t < trials; ++t) {
    scene.reset(0);
    scene.stepFrames(50);
    const Eigen::Isometry3d start = scene.objectPose();
    for (int p = 0; p < phases; ++p) {
      Eigen::VectorXd a(scene.actionDim());
      for (int i = 0; i < a.size(); ++i) a[i] = uniform(rng);
      scene.setAction(a);
      scene.stepFrames(frames);
    }
    const Eigen::Isometry3d end = scene.objectPose();
    const bool near = (end.translation() - start.translation()).norm() < 0.03;
    const bool upright = end.linear().col(2).dot(start.linear().col(2)) > std::cos(25 * M_PI / 180);
    if (near && upright) out.turns.push_back(rotationAboutOwnZ(start, end));
  }
  std::sort(out.turns.begin(), out.turns.end());
  return out;
}

}  // namespace modex
