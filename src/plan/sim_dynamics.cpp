#include "modex/plan/sim_dynamics.h"

#include <algorithm>
#include <cstring>
#include <thread>

namespace modex::plan {

SimDynamics::SimDynamics(std::shared_ptr<const SimModel> model, Setting setting, int threads)
    : model_(std::move(model)), setting_(setting) {
  for (int i = 0; i < std::max(1, threads); ++i) workers_.push_back(std::make_unique<SimHand>(model_));
  start_ = std::make_unique<SimHand>(model_);
}

namespace {
void copyState(const mjModel* m, const mjData* from, mjData* to) {
  to->time = from->time;
  std::memcpy(to->qpos, from->qpos, sizeof(mjtNum) * m->nq);
  std::memcpy(to->qvel, from->qvel, sizeof(mjtNum) * m->nv);
  std::memcpy(to->act, from->act, sizeof(mjtNum) * m->na);
  std::memcpy(to->qacc_warmstart, from->qacc_warmstart, sizeof(mjtNum) * m->nv);
  std::memcpy(to->ctrl, from->ctrl, sizeof(mjtNum) * m->nu);
}
}  // namespace

void SimDynamics::setStart(const SimHand& hand) {
  copyState(model_->mj(), hand.mjdata(), start_->mjdata());
  for (int i = 0; i < hand.actionDim(); ++i) start_->setFault(i, hand.fault(i));
}

void SimDynamics::rollout(const torch::Tensor&, const torch::Tensor& actions, torch::Tensor* traj) {
  const int64_t n = actions.size(0), h = actions.size(1), a = actions.size(2);
  const int s = stateDim();
  if (!traj->defined() || traj->size(0) != n || traj->size(1) != h) *traj = torch::empty({n, h, s});
  const torch::Tensor acts = actions.contiguous();
  const float* in = acts.data_ptr<float>();
  float* out = traj->data_ptr<float>();
  const mjModel* m = model_->mj();
  auto work = [&](size_t w) {
    SimHand& hand = *workers_[w];
    Eigen::VectorXd action(a), tips;
    for (int64_t i = static_cast<int64_t>(w); i < n; i += static_cast<int64_t>(workers_.size())) {
      copyState(m, start_->mjdata(), hand.mjdata());
      for (int64_t t = 0; t < h; ++t) {
        for (int64_t k = 0; k < a; ++k) action[k] = in[(i * h + t) * a + k];
        hand.setAction(action);
        hand.controlStep(setting_);
        hand.fingertips(&tips);
        for (int k = 0; k < s; ++k) out[(i * h + t) * s + k] = static_cast<float>(tips[k]);
      }
    }
  };
  std::vector<std::thread> pool;
  for (size_t w = 1; w < workers_.size() && static_cast<int64_t>(w) < n; ++w) pool.emplace_back(work, w);
  work(0);
  for (auto& t : pool) t.join();
}

}  // namespace modex::plan
