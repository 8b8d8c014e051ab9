#include "modex/core/inhand.h"

#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>

#include "modex/core/action_map.h"
#include "modex/core/error.h"

namespace modex {

namespace fs = std::filesystem;

namespace {

// MuJoCo's default error handler exits the process; a bad scene must be an exception.
void throwingMujocoError(const char* msg) { throw Error(std::string("MuJoCo: ") + msg); }

std::string joinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

// How long a new variant's object is left to come to rest on the relaxed hand.
constexpr double kSettleSeconds = 3.0;
// N s/m and N m s/rad on the object's free joint for the first two thirds of settling
// at rest: moving less than kRestSpeed on average over the last kRestWindow of settling
constexpr double kRestSpeed = 0.004, kRestWindow = 0.25;
constexpr double kSettleDampingLinear = 5.0, kSettleDampingAngular = 0.005;

template <typename T>
T field(const YAML::Node& node, const std::string& key, const std::string& where) {
  const YAML::Node v = node[key];
  if (!v) throw Error(where + ": missing field '" + key + "'");
  try {
    return v.as<T>();
  } catch (const YAML::Exception& e) {
    throw Error(where + ": field '" + key + "' is malformed: " + e.what());
  }
}

InHandTable readTable(const std::string& root) {
  const std::string path = (fs::path(root) / "models" / "myohand" / "inhand_objects.yaml").string();
  YAML::Node y;
  try {
    y = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw Error("cannot read the in-hand object table " + path + " (scripts/generate_hand_models.py writes it): " +
                e.what());
  }
  InHandTable t;
  t.scene_path = (fs::path(root) / field<std::string>(y, "scene", path)).string();
  const YAML::Node palm_up = y["palm_up"];
  t.palm_up_joint = field<std::string>(palm_up, "joint", path + " palm_up");
  t.palm_up_angle = field<double>(palm_up, "angle", path + " palm_up");
  const YAML::Node palm = y["palm"];
  t.palm_geom = field<std::string>(palm, "geom", path + " palm");
  const auto n = field<std::vector<double>>(palm, "normal", path + " palm");
  if (n.size() != 3) throw Error(path + ": palm.normal needs 3 values");
  t.palm_normal_local = Eigen::Vector3d(n[0], n[1], n[2]).normalized();
  t.goal_below_m = field<double>(y, "goal_below_m", path);
  t.target_above_m = field<double>(y, "target_above_m", path);
  const YAML::Node tasks = y["tasks"];
  if (!tasks || !tasks.IsMap()) throw Error(path + ": missing map 'tasks'");
  for (const auto& kv : tasks) {
    InHandTask task;
    task.name = kv.first.as<std::string>();
    const std::string where = path + " task " + task.name;
    task.condim = field<int>(kv.second, "condim", where);
    const YAML::Node goal = kv.second["goal"];
    const std::string kind = field<std::string>(goal, "kind", where + " goal");
    if (kind == "quarter_turn_z") {
      task.goal = InHandTask::Goal::kQuarterTurnZ;
    } else if (kind == "euler_xyz") {
      task.goal = InHandTask::Goal::kEulerXYZ;
      const char* axes[3] = {"x", "y", "z"};
      for (int i = 0; i < 3; ++i) {
        const auto r = field<std::vector<double>>(goal, axes[i], where + " goal");
        if (r.size() != 2) throw Error(where + ": goal." + axes[i] + " needs [lo, hi]");
        task.euler_lo[i] = r[0];
        task.euler_hi[i] = r[1];
      }
    } else {
      throw Error(where + ": unknown goal kind '" + kind + "' (known: quarter_turn_z, euler_xyz)");
    }
    for (const auto& v : kv.second["variants"]) {
      InHandVariant var;
      var.name = field<std::string>(v, "name", where + " variant");
      var.type = field<std::string>(v, "type", where + " variant " + var.name);
      var.size = field<std::vector<double>>(v, "size", where + " variant " + var.name);
      var.marker_half = field<double>(v, "marker_half", where + " variant " + var.name);
      const size_t want = (var.type == "capsule" || var.type == "cylinder") ? 2 : 3;
      if ((var.type != "capsule" && var.type != "cylinder" && var.type != "box" && var.type != "ellipsoid") ||
          var.size.size() != want) {
        throw Error(where + " variant " + var.name + ": type '" + var.type + "' with " +
                    std::to_string(var.size.size()) + " sizes is not an ellipsoid, box (3), cylinder or capsule (2)");
      }
      task.variants.push_back(var);
    }
    if (task.variants.empty()) throw Error(where + ": no variants");
    t.tasks.push_back(task);
  }
  return t;
}

// Sets attribute `attr` of the element <tag name="name" ...> in an MJCF text.
void setAttribute(std::string* xml, const std::string& tag, const std::string& name, const std::string& attr,
                  const std::string& value) {
  const std::string key = "<" + tag + " name=\"" + name + "\"";
  const size_t start = xml->find(key);
  if (start == std::string::npos) throw Error("in-hand scene template: no <" + tag + " name=\"" + name + "\">");
  const size_t end = xml->find('>', start);
  const std::string needle = " " + attr + "=\"";
  const size_t a = xml->find(needle, start);
  if (a != std::string::npos && a < end) {
    const size_t v0 = a + needle.size();
    const size_t v1 = xml->find('"', v0);
    xml->replace(v0, v1 - v0, value);
  } else {
    const size_t at = (*xml)[end - 1] == '/' ? end - 1 : end;
    xml->insert(at, needle + value + "\" ");
  }
}

std::string numbers(const std::vector<double>& v) {
  std::ostringstream s;
  s.precision(9);
  for (size_t i = 0; i < v.size(); ++i) s << (i ? " " : "") << v[i];
  return s.str();
}

mjModel* compileText(const std::string& xml, const std::string& what) {
  auto vfs = std::make_unique<mjVFS>();  // about 2 MB: not on the stack
  mj_defaultVFS(vfs.get());
  const char* file = "inhand_variant.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), file, static_cast<int>(xml.size())) != 0) {
    throw Error("MuJoCo: cannot make a virtual file for " + what);
  }
  std::memcpy(vfs->filedata[mj_findFileVFS(vfs.get(), file)], xml.data(), xml.size());
  char error[1000] = "";
  mjModel* m = mj_loadXML(file, vfs.get(), error, sizeof(error));
  mj_deleteVFS(vfs.get());
  if (!m) throw Error("cannot compile the in-hand scene for " + what + ": " + error);
  return m;
}

// How far the geom reaches along unit direction n (object frame): its support.
double support(const InHandVariant& v, const Eigen::Vector3d& n) {
  const auto& s = v.size;
  if (v.type == "box") return std::abs(n.x()) * s[0] + std::abs(n.y()) * s[1] + std::abs(n.z()) * s[2];
  if (v.type == "ellipsoid") return Eigen::Vector3d(s[0] * n.x(), s[1] * n.y(), s[2] * n.z()).norm();
  const double c = std::abs(n.z());
  if (v.type == "cylinder") return s[0] * std::sqrt(std::max(0.0, 1.0 - c * c)) + s[1] * c;
  return s[0] + s[1] * c;  // capsule
}

Eigen::Vector3d vec3(const double* p) { return Eigen::Vector3d(p[0], p[1], p[2]); }
Eigen::Matrix3d mat3(const double* r) {  // MuJoCo's row-major xmat
  Eigen::Matrix3d m;
  m << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  return m;
}

}  // namespace

std::vector<std::string> InHandTask::variantNames() const {
  std::vector<std::string> n;
  for (const auto& v : variants) n.push_back(v.name);
  return n;
}

std::vector<std::string> InHandTable::taskNames() const {
  std::vector<std::string> n;
  for (const auto& t : tasks) n.push_back(t.name);
  return n;
}

const InHandTask& InHandTable::task(const std::string& name) const {
  for (const auto& t : tasks)
    if (t.name == name) return t;
  throw Error("unknown in-hand task '" + name + "' (known: " + joinNames(taskNames()) + ")");
}

const InHandVariant& InHandTable::variant(const InHandTask& t, const std::string& name) const {
  for (const auto& v : t.variants)
    if (v.name == name) return v;
  throw Error("unknown object variant '" + name + "' for in-hand task '" + t.name +
              "' (known: " + joinNames(t.variantNames()) + ")");
}

const InHandTable& inhandTable(const std::string& root) {
  static std::mutex mu;
  static std::map<std::string, std::unique_ptr<InHandTable>> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto& slot = cache[root];
  if (!slot) slot = std::make_unique<InHandTable>(readTable(root));
  return *slot;
}

std::shared_ptr<const InHandModel> InHandModel::load(const std::string& task_name, const std::string& variant_name,
                                                     const std::string& root) {
  static std::mutex mu;
  static std::map<std::string, std::shared_ptr<const InHandModel>> cache;
  const InHandTable& table = inhandTable(root);
  const InHandTask& task = table.task(task_name);
  const InHandVariant& var = table.variant(task, variant_name);
  const std::string key = root + "|" + task_name + "|" + variant_name;
  std::lock_guard<std::mutex> lock(mu);
  if (auto it = cache.find(key); it != cache.end()) return it->second;

  static std::once_flag once;
  std::call_once(once, [] { mju_user_error = throwingMujocoError; });
  const std::string what = "in-hand task '" + task_name + "' variant '" + variant_name + "'";
  std::ifstream in(table.scene_path);
  if (!in) throw Error("cannot read the in-hand scene " + table.scene_path + " (scripts/generate_hand_models.py)");
  std::stringstream buf;
  buf << in.rdbuf();
  std::string xml = buf.str();
  for (const std::string body : {"object", "target"}) {
    setAttribute(&xml, "geom", body, "type", var.type);
    setAttribute(&xml, "geom", body, "size", numbers(var.size));
    setAttribute(&xml, "site", body + "_top", "pos", numbers({0, 0, var.marker_half}));
    setAttribute(&xml, "site", body + "_bot", "pos", numbers({0, 0, -var.marker_half}));
  }
  setAttribute(&xml, "geom", "object", "condim", std::to_string(task.condim));

  std::shared_ptr<InHandModel> im(new InHandModel());
  im->task_ = task;
  im->variant_ = var;
  im->hand_ = loadHand("myohand", root);
  im->model_ = compileText(xml, what);
  mjModel* m = im->model_;
  auto id = [&](mjtObj type, const std::string& name, const char* kind) {
    const int i = mj_name2id(m, type, name.c_str());
    if (i < 0) throw Error(table.scene_path + ": no " + kind + " named '" + name + "'");
    return i;
  };
  for (const auto& a : im->hand_.actuators) im->actuators.push_back(id(mjOBJ_ACTUATOR, a, "actuator"));
  for (const auto& f : im->hand_.fingertips) im->fingertip_sites.push_back(id(mjOBJ_SITE, f, "site"));
  if (m->nu != static_cast<int>(im->actuators.size())) {
    throw Error(table.scene_path + ": " + std::to_string(m->nu) + " actuators, the hand's YAML names " +
                std::to_string(im->actuators.size()));
  }
  im->object_body = id(mjOBJ_BODY, "object", "body");
  im->object_geom = id(mjOBJ_GEOM, "object", "geom");
  im->object_joint = id(mjOBJ_JOINT, "object_free", "joint");
  im->top_site = id(mjOBJ_SITE, "object_top", "site");
  im->bot_site = id(mjOBJ_SITE, "object_bot", "site");
  im->eps_ball_site = id(mjOBJ_SITE, "eps_ball", "site");
  im->target_body = id(mjOBJ_BODY, "target", "body");
  im->target_mocap = m->body_mocapid[im->target_body];
  if (im->target_mocap < 0) throw Error(table.scene_path + ": body 'target' is not a mocap body");
  im->palm_joint = id(mjOBJ_JOINT, table.palm_up_joint, "joint");
  const int palm_geom = id(mjOBJ_GEOM, table.palm_geom, "geom");

  // Find where the object rests: the hand relaxed (no activation) and palm up,
  // the object in its start orientation put just clear of the palm, then left
  // to settle. The palm's centre first; a round object that rolls away from it
  // is tried further along the hand and then turned a quarter about the palm's
  // normal; the first place where it stays is kept.
  mjData* d = mj_makeData(m);
  if (!d) throw Error("MuJoCo: cannot allocate mjData for " + what);
  struct DataGuard {
    mjData* d;
    ~DataGuard() { mj_deleteData(d); }
  } guard{d};
  auto palmFrame = [&](Eigen::Vector3d* centre, Eigen::Vector3d* normal, Eigen::Vector3d* along) {
    const Eigen::Matrix3d r = mat3(d->geom_xmat + 9 * palm_geom);
    const Eigen::Vector3d half = vec3(m->geom_size + 3 * palm_geom);
    *normal = r * table.palm_normal_local;
    if (along) *along = r.col(2);  // the hand's length: wrist to fingers
    *centre = vec3(d->geom_xpos + 3 * palm_geom) + *normal * half.cwiseProduct(table.palm_normal_local).cwiseAbs().sum();
  };
  const int qa = m->jnt_qposadr[im->object_joint];
  const int dof = m->jnt_dofadr[im->object_joint];
  const Eigen::Quaterniond q_start(m->qpos0[qa + 3], m->qpos0[qa + 4], m->qpos0[qa + 5], m->qpos0[qa + 6]);
  const int settle_steps = static_cast<int>(std::lround(kSettleSeconds / m->opt.timestep));
  double free_damping[6];  // the scene's own, restored after each damped phase
  for (int i = 0; i < 6; ++i) free_damping[i] = m->dof_damping[dof + i];
  struct Place {
    double along, turn;
  };
  const Place places[] = {{0, 0}, {0.015, 0}, {-0.015, 0}, {0, M_PI / 2}, {0.015, M_PI / 2}};
  std::ostringstream tried;
  bool rests = false;
  for (const Place& place : places) {
    mj_resetData(m, d);
    d->qpos[m->jnt_qposadr[im->palm_joint]] = table.palm_up_angle;
    mj_forward(m, d);
    Eigen::Vector3d centre, normal, along;
    palmFrame(&centre, &normal, &along);
    const Eigen::Quaterniond q = Eigen::AngleAxisd(place.turn, normal) * q_start;
    const Eigen::Vector3d drop = centre + along * place.along + normal * (support(var, q.conjugate() * normal) + 0.001);
    for (int i = 0; i < 3; ++i) d->qpos[qa + i] = drop[i];
    d->qpos[qa + 3] = q.w();
    d->qpos[qa + 4] = q.x();
    d->qpos[qa + 5] = q.y();
    d->qpos[qa + 6] = q.z();
    for (int i = 0; i < m->nu; ++i) d->ctrl[i] = 0;
    mj_forward(m, d);
    // Placed gently: the object's motion is damped for the first two thirds (its
    // tipping from the start orientation would otherwise roll a round object out
    // of the hollow it comes to rest in), then undamped, so what is kept is a
    // rest that holds without help.
    for (int i = 0; i < 6; ++i) m->dof_damping[dof + i] = free_damping[i] + (i < 3 ? kSettleDampingLinear : kSettleDampingAngular);
    Eigen::Vector3d before = Eigen::Vector3d::Zero();
    const int last = settle_steps - static_cast<int>(std::lround(kRestWindow / m->opt.timestep));
    for (int k = 0; k < settle_steps; ++k) {
      if (k == 2 * settle_steps / 3) {
        for (int i = 0; i < 6; ++i) m->dof_damping[dof + i] = free_damping[i];
      }
      if (k == last) before = vec3(d->xpos + 3 * im->object_body);
      mj_step(m, d);
    }
    mj_forward(m, d);  // poses of the final qpos (mj_step leaves those it started from)
    const Eigen::Vector3d rest = vec3(d->xpos + 3 * im->object_body);
    palmFrame(&im->palm_centre_, &im->palm_normal_, nullptr);
    const double off = (rest - im->palm_centre_).norm();
    const double speed = (rest - before).norm() / kRestWindow;
    if (rest.allFinite() && d->warning[mjWARN_BADQACC].number == 0 && off < 0.075 && speed < kRestSpeed &&
        (rest - im->palm_centre_).dot(im->palm_normal_) > 0) {
      rests = true;
      im->settle_speed_ = speed;
      break;
    }
    tried << (tried.tellp() > 0 ? "; " : "") << "from " << place.along << " m along the hand, turned " << place.turn
          << " rad: " << off << " m from the palm's centre at " << speed << " m/s";
  }
  if (!rests) throw Error(what + ": the object does not come to rest on the palm (" + tried.str() + ")");
  const Eigen::Vector3d rest = vec3(d->xpos + 3 * im->object_body);
  im->start_qpos_.assign(d->qpos, d->qpos + m->nq);
  // The goals sit by the resting place: eps_ball below it, the orientation marker above.
  for (int i = 0; i < 3; ++i) {
    m->site_pos[3 * im->eps_ball_site + i] = rest[i] - (i == 2 ? table.goal_below_m : 0.0);
    m->body_pos[3 * im->target_body + i] = rest[i] + (i == 2 ? table.target_above_m : 0.0);
  }
  cache[key] = im;
  return im;
}

InHandModel::~InHandModel() {
  if (model_) mj_deleteModel(model_);
}

Eigen::Vector3d InHandModel::startObjectPosition() const {
  const int qa = model_->jnt_qposadr[object_joint];
  return Eigen::Vector3d(start_qpos_[qa], start_qpos_[qa + 1], start_qpos_[qa + 2]);
}

// ------------------------------------------------------------------ outcome, quaternions
InHandOutcome evaluateInHand(const Eigen::VectorXd& state, const Eigen::Vector3d& goal_position,
                             const Eigen::Vector3d& goal_axis, const InHandOptions& o) {
  if (state.size() != kInHandStateDim) {
    throw Error("in-hand state has " + std::to_string(state.size()) + " values, expected " +
                std::to_string(kInHandStateDim));
  }
  InHandOutcome r;
  const Eigen::Vector3d pos = state.segment<3>(kInHandObjectPos), axis = state.segment<3>(kInHandObjectAxis);
  r.position_error = (pos - goal_position).norm();
  const double n = axis.norm() * goal_axis.norm();
  r.cos = n > 0 ? axis.dot(goal_axis) / n : 0.0;
  r.dropped = !(r.position_error <= o.drop_distance_m);  // a non-finite state counts as dropped
  r.solved = r.cos > o.success_cos && !r.dropped;
  r.reward = -o.reward_position * r.position_error + o.reward_orientation * r.cos - o.reward_drop * (r.dropped ? 1 : 0);
  return r;
}

bool checkUnitQuaternion(const Eigen::Vector4d& q, std::string* reason) {
  if (!q.allFinite()) {
    if (reason) *reason = "goal quaternion has non-finite values";
    return false;
  }
  if (std::abs(q.norm() - 1.0) > 1e-3) {
    if (reason) {
      std::ostringstream s;
      s << "goal quaternion (w, x, y, z) is not a unit quaternion: its norm is " << q.norm();
      *reason = s.str();
    }
    return false;
  }
  return true;
}

Eigen::Vector3d quaternionZAxis(const Eigen::Vector4d& q) {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized() * Eigen::Vector3d::UnitZ();
}

Eigen::Vector4d eulerXYZToQuaternion(double x, double y, double z) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(x, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(y, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(z, Eigen::Vector3d::UnitZ());
  return Eigen::Vector4d(q.w(), q.x(), q.y(), q.z());
}

// ------------------------------------------------------------------------- environment
InHandEnv::InHandEnv(const std::string& task, InHandOptions options, const std::string& root)
    : task_(inhandTable(root).task(task)), options_(options), root_(root) {
  if (options_.frames_per_step < 1 || options_.max_steps < 1) {
    throw Error("in-hand options: frames_per_step and max_steps must be at least 1");
  }
  reset(0);
}

InHandEnv::~InHandEnv() {
  if (data_) mj_deleteData(data_);
  if (own_model_) mj_deleteModel(own_model_);
}

void InHandEnv::bind(std::shared_ptr<const InHandModel> model) {
  if (model_ == model) return;
  mjModel* own = nullptr;
  if (options_.hand_only) {
    own = mj_copyModel(nullptr, model->mj());
    if (!own) throw Error("MuJoCo: cannot copy in-hand variant '" + model->variant().name + "'");
    own->geom_contype[model->object_geom] = 0;
    own->geom_conaffinity[model->object_geom] = 0;
  }
  mjData* d = mj_makeData(own ? own : model->mj());
  if (!d) {
    if (own) mj_deleteModel(own);
    throw Error("MuJoCo: cannot allocate mjData for in-hand variant '" + model->variant().name + "'");
  }
  if (data_) mj_deleteData(data_);
  if (own_model_) mj_deleteModel(own_model_);
  data_ = d;
  own_model_ = own;
  model_ = std::move(model);
}

Eigen::VectorXd InHandEnv::reset(std::uint64_t seed, const std::string& variant) {
  // Always the same draws in the same order, so a seed fixes the goal and pose
  // whether or not the variant is given.
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, task_.variants.size() - 1);
  const size_t drawn = pick(rng);
  const std::string name = variant.empty() ? task_.variants[drawn].name : variant;
  const InHandTable& table = inhandTable(root_);
  table.variant(task_, name);  // unknown names are refused before anything changes
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * u01(rng); };
  Eigen::Vector4d goal;
  if (task_.goal == InHandTask::Goal::kQuarterTurnZ) {
    const double sign = u01(rng) < 0.5 ? -1.0 : 1.0;
    goal = eulerXYZToQuaternion(0, 0, sign * M_PI / 2);
  } else {
    double e[3];
    for (int i = 0; i < 3; ++i) e[i] = uniform(task_.euler_lo[i], task_.euler_hi[i]);
    goal = eulerXYZToQuaternion(e[0], e[1], e[2]);
  }
  const double dx = uniform(-options_.pose_shift_m, options_.pose_shift_m);
  const double dy = uniform(-options_.pose_shift_m, options_.pose_shift_m);
  const double turn = uniform(-options_.pose_turn_rad, options_.pose_turn_rad);

  bind(InHandModel::load(task_.name, name, root_));
  const mjModel* m = mj();
  mj_resetData(m, data_);
  std::copy(model_->startQpos().begin(), model_->startQpos().end(), data_->qpos);
  if (options_.start == InHandOptions::Start::kAuthors) {
    const int qa = m->jnt_qposadr[model_->object_joint];
    const Eigen::Quaterniond settled(data_->qpos[qa + 3], data_->qpos[qa + 4], data_->qpos[qa + 5], data_->qpos[qa + 6]);
    const Eigen::Quaterniond authors(m->qpos0[qa + 3], m->qpos0[qa + 4], m->qpos0[qa + 5], m->qpos0[qa + 6]);
    const Eigen::Vector3d n = model_->palmNormal();
    const InHandVariant& v = model_->variant();
    // lifted along the palm's normal by the difference of the two orientations' extents, plus 1 mm
    const double lift = support(v, authors.conjugate() * n) - support(v, settled.conjugate() * n) + 0.001;
    for (int i = 0; i < 3; ++i) data_->qpos[qa + i] += lift * n[i];
    data_->qpos[qa + 3] = authors.w();
    data_->qpos[qa + 4] = authors.x();
    data_->qpos[qa + 5] = authors.y();
    data_->qpos[qa + 6] = authors.z();
    // where the settled object lay in a hollow (a round one against a finger), the
    // turned one may still touch: lifted further until nothing penetrates it
    for (int round = 0; round < 20; ++round) {
      mj_forward(m, data_);
      double deepest = 0;
      for (int c = 0; c < data_->ncon; ++c) {
        const mjContact& con = data_->contact[c];
        if (con.geom1 == model_->object_geom || con.geom2 == model_->object_geom) deepest = std::min(deepest, con.dist);
      }
      if (deepest > -1e-5) break;
      for (int i = 0; i < 3; ++i) data_->qpos[qa + i] += (0.0005 - deepest) * n[i];
    }
  }
  if (options_.randomise_object_pose) {
    const int qa = m->jnt_qposadr[model_->object_joint];
    data_->qpos[qa] += dx;
    data_->qpos[qa + 1] += dy;
    const Eigen::Quaterniond q = Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()) *
                                 Eigen::Quaterniond(data_->qpos[qa + 3], data_->qpos[qa + 4], data_->qpos[qa + 5],
                                                    data_->qpos[qa + 6]);
    data_->qpos[qa + 3] = q.w();
    data_->qpos[qa + 4] = q.x();
    data_->qpos[qa + 5] = q.y();
    data_->qpos[qa + 6] = q.z();
  }
  goal_quat_ = goal;
  for (int i = 0; i < 4; ++i) data_->mocap_quat[4 * model_->target_mocap + i] = goal[i];
  mj_forward(m, data_);
  steps_ = 0;
  done_ = false;
  return state();
}

bool InHandEnv::setGoal(const Eigen::Vector4d& q, std::string* reason) {
  if (!checkUnitQuaternion(q, reason)) return false;
  goal_quat_ = q.normalized();
  for (int i = 0; i < 4; ++i) data_->mocap_quat[4 * model_->target_mocap + i] = goal_quat_[i];
  mj_kinematics(mj(), data_);
  return true;
}

InHandStep InHandEnv::step(const Eigen::VectorXd& action) {
  if (done_) throw Error("in-hand episode has ended (dropped or " + std::to_string(options_.max_steps) +
                         " steps): reset first");
  if (action.size() != actionDim()) {
    throw Error("in-hand action has " + std::to_string(action.size()) + " values, expected " +
                std::to_string(actionDim()) + " (the muscles)");
  }
  for (int i = 0; i < action.size(); ++i) {
    if (!std::isfinite(action[i])) {
      throw Error("in-hand action[" + std::to_string(i) + "] (" + model_->hand().actuators[i] + ") is not finite");
    }
  }
  const mjModel* m = mj();
  writeControls(action.data(), data_);
  for (int f = 0; f < options_.frames_per_step; ++f) mj_step(m, data_);
  ++steps_;
  InHandStep s;
  s.state = state();
  s.outcome = evaluateInHand(s.state, goalPosition(), goalAxis(), options_);
  if (options_.hand_only) s.outcome.dropped = s.outcome.solved = false;
  done_ = s.outcome.dropped || steps_ >= options_.max_steps;
  s.done = done_;
  return s;
}

void InHandEnv::writeControls(const double* action, mjData* d) const {
  const mjModel* m = mj();
  for (int i = 0; i < actionDim(); ++i) {
    const int id = model_->actuators[i];
    const double lo = m->actuator_ctrlrange[2 * id], hi = m->actuator_ctrlrange[2 * id + 1];
    const double c = actionToControl(model_->hand().action_map, action[i], lo, hi);
    d->ctrl[id] = m->actuator_ctrllimited[id] ? std::clamp(c, lo, hi) : c;
  }
}

Eigen::VectorXd InHandEnv::state() const { return stateOf(data_); }

Eigen::VectorXd InHandEnv::stateOf(const mjData* d) const {
  Eigen::VectorXd s(kInHandStateDim);
  for (size_t k = 0; k < model_->fingertip_sites.size(); ++k) {
    s.segment<3>(3 * k) = vec3(d->site_xpos + 3 * model_->fingertip_sites[k]);
  }
  s.segment<3>(kInHandObjectPos) = vec3(d->xpos + 3 * model_->object_body);
  if (options_.axis == InHandAxis::kUnit) {
    const double* r = d->xmat + 9 * model_->object_body;
    s.segment<3>(kInHandObjectAxis) = Eigen::Vector3d(r[2], r[5], r[8]);
  } else {
    s.segment<3>(kInHandObjectAxis) =
        (vec3(d->site_xpos + 3 * model_->top_site) - vec3(d->site_xpos + 3 * model_->bot_site)) / 0.07;
  }
  return s;
}

InHandOutcome InHandEnv::outcome() const { return evaluateInHand(state(), goalPosition(), goalAxis(), options_); }

Eigen::Vector3d InHandEnv::goalPosition() const { return vec3(data_->site_xpos + 3 * model_->eps_ball_site); }

}  // namespace modex
