#include "modex/core/random_drive.h"

#include <cmath>

namespace modex {

Eigen::VectorXd RandomDriveReport::extent() const {
  return (fingertip_max - fingertip_min).rowwise().norm();
}

RandomDriveReport driveRandomly(SimHand& hand, Setting setting, double sim_seconds) {
  const int fingers = hand.stateDim() / 3;
  RandomDriveReport r;
  r.fingertip_min = Eigen::MatrixXd::Constant(fingers, 3, INFINITY);
  r.fingertip_max = Eigen::MatrixXd::Constant(fingers, 3, -INFINITY);
  const double t0 = hand.time();
  Eigen::VectorXd prev = hand.fingertips(), tips;
  while (hand.time() - t0 < sim_seconds) {
    hand.setAction(hand.randomAction());
    const double before = hand.time();
    hand.controlStep(setting);
    hand.fingertips(&tips);
    ++r.control_steps;
    if (!tips.allFinite()) {
      r.all_finite = false;
      break;
    }
    const double dt = hand.time() - before;
    for (int k = 0; k < fingers; ++k) {
      const Eigen::Vector3d p = tips.segment<3>(3 * k);
      r.max_fingertip_speed = std::max(r.max_fingertip_speed, (p - prev.segment<3>(3 * k)).norm() / dt);
      r.max_fingertip_distance = std::max(r.max_fingertip_distance, p.norm());
      r.fingertip_min.row(k) = r.fingertip_min.row(k).cwiseMin(p.transpose());
      r.fingertip_max.row(k) = r.fingertip_max.row(k).cwiseMax(p.transpose());
    }
    prev = tips;
    const mjModel* m = hand.model().mj();
    const mjData* d = hand.mjdata();
    for (int j = 0; j < m->njnt; ++j) {
      if (!m->jnt_limited[j]) continue;
      const double q = d->qpos[m->jnt_qposadr[j]];
      const double past = std::max(m->jnt_range[2 * j] - q, q - m->jnt_range[2 * j + 1]);
      r.max_joint_limit_violation = std::max(r.max_joint_limit_violation, past);
    }
  }
  r.sim_seconds = hand.time() - t0;
  r.instabilities = hand.instabilityCount();
  return r;
}

SettlingReport measureSettling(const std::shared_ptr<const SimModel>& model, int samples) {
  SimHand a(model), b(model);
  a.reset(1);
  b.reset(2);
  const int frames = model->description().skip_frames_quasi_static, fingers = model->description().state_dim / 3;
  auto tipDistances = [&](const Eigen::VectorXd& p, const Eigen::VectorXd& q) -> Eigen::VectorXd {
    return (p - q).reshaped(3, fingers).colwise().norm().transpose();
  };
  SettlingReport r;
  r.start_dependence_per_tip = Eigen::VectorXd::Zero(fingers);
  for (int i = 0; i < samples; ++i) {
    const Eigen::VectorXd action = a.randomAction();
    b.setAction(b.randomAction());  // b starts somewhere else
    b.stepFrames(frames);
    a.setAction(action);
    b.setAction(action);
    a.stepFrames(frames);
    b.stepFrames(frames);
    const Eigen::VectorXd settled = a.fingertips();
    r.start_dependence_per_tip += tipDistances(settled, b.fingertips()) / samples;
    a.stepFrames(4 * frames);
    r.drift += tipDistances(a.fingertips(), settled).mean() / samples;
  }
  r.start_dependence = r.start_dependence_per_tip.mean();
  return r;
}

}  // namespace modex
