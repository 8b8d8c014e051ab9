#include "modex/rl/sac.h"

#include <cmath>
#include <cstring>
#include <sstream>

#include "../learn/adam_io.h"
#include "modex/core/error.h"

namespace modex::rl {

// ------------------------------------------------------------------ config
nlohmann::json SacConfig::toJson() const {
  return {{"hidden", hidden},
          {"learning_rate", learning_rate},
          {"batch_size", batch_size},
          {"tau", tau},
          {"gamma", gamma},
          {"buffer_size", buffer_size},
          {"learning_starts", learning_starts},
          {"initial_entropy_coef", initial_entropy_coef},
          {"target_entropy", target_entropy}};
}

SacConfig SacConfig::fromJson(const nlohmann::json& j) {
  SacConfig c;
  c.hidden = j.at("hidden").get<std::vector<int>>();
  c.learning_rate = j.at("learning_rate");
  c.batch_size = j.at("batch_size");
  c.tau = j.at("tau");
  c.gamma = j.at("gamma");
  c.buffer_size = j.at("buffer_size");
  c.learning_starts = j.at("learning_starts");
  c.initial_entropy_coef = j.at("initial_entropy_coef");
  c.target_entropy = j.at("target_entropy");
  return c;
}

// ------------------------------------------------------------------ replay buffer
ReplayBuffer::ReplayBuffer(long capacity, int observation_dim, int action_dim)
    : capacity_(capacity), obs_dim_(observation_dim), act_dim_(action_dim) {
  if (capacity <= 0 || observation_dim <= 0 || action_dim <= 0) {
    throw Error("a replay buffer needs a positive capacity and dimensions");
  }
}

void ReplayBuffer::add(const float* o, const float* a, float r, const float* o2, bool terminal) {
  // Grown on demand up to the capacity: a 1e6-transition buffer is not allocated for a 10k run.
  if (size_ < capacity_ && next_ == size_) {
    obs_.insert(obs_.end(), o, o + obs_dim_);
    next_obs_.insert(next_obs_.end(), o2, o2 + obs_dim_);
    act_.insert(act_.end(), a, a + act_dim_);
    rew_.push_back(r);
    term_.push_back(terminal ? 1.f : 0.f);
    ++size_;
  } else {
    std::memcpy(&obs_[next_ * obs_dim_], o, sizeof(float) * obs_dim_);
    std::memcpy(&next_obs_[next_ * obs_dim_], o2, sizeof(float) * obs_dim_);
    std::memcpy(&act_[next_ * act_dim_], a, sizeof(float) * act_dim_);
    rew_[next_] = r;
    term_[next_] = terminal ? 1.f : 0.f;
  }
  next_ = (next_ + 1) % capacity_;
}

ReplayBuffer::Batch ReplayBuffer::sample(int batch_size, std::mt19937_64& rng) const {
  if (size_ == 0) throw Error("cannot sample an empty replay buffer");
  std::uniform_int_distribution<long> pick(0, size_ - 1);
  Batch b;
  b.observations = torch::empty({batch_size, obs_dim_});
  b.next_observations = torch::empty({batch_size, obs_dim_});
  b.actions = torch::empty({batch_size, act_dim_});
  b.rewards = torch::empty({batch_size, 1});
  b.terminals = torch::empty({batch_size, 1});
  float* po = b.observations.data_ptr<float>();
  float* po2 = b.next_observations.data_ptr<float>();
  float* pa = b.actions.data_ptr<float>();
  float* pr = b.rewards.data_ptr<float>();
  float* pt = b.terminals.data_ptr<float>();
  for (int i = 0; i < batch_size; ++i) {
    const long k = pick(rng);
    std::memcpy(po + i * obs_dim_, &obs_[k * obs_dim_], sizeof(float) * obs_dim_);
    std::memcpy(po2 + i * obs_dim_, &next_obs_[k * obs_dim_], sizeof(float) * obs_dim_);
    std::memcpy(pa + i * act_dim_, &act_[k * act_dim_], sizeof(float) * act_dim_);
    pr[i] = rew_[k];
    pt[i] = term_[k];
  }
  return b;
}

namespace {
template <typename T>
void putPod(std::string* out, T v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
T getPod(const std::string& in, size_t* pos, const std::string& where) {
  if (*pos + sizeof(T) > in.size()) throw Error(where + ": the replay buffer is truncated");
  T v;
  std::memcpy(&v, in.data() + *pos, sizeof(T));
  *pos += sizeof(T);
  return v;
}
void putFloats(std::string* out, const std::vector<float>& v) {
  out->append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
}
void getFloats(const std::string& in, size_t* pos, size_t n, std::vector<float>* v, const std::string& where) {
  if (*pos + n * sizeof(float) > in.size()) throw Error(where + ": the replay buffer is truncated");
  v->resize(n);
  std::memcpy(v->data(), in.data() + *pos, n * sizeof(float));
  *pos += n * sizeof(float);
}
}  // namespace

std::string ReplayBuffer::serialise() const {
  std::string out;
  putPod<std::int64_t>(&out, capacity_);
  putPod<std::int64_t>(&out, size_);
  putPod<std::int64_t>(&out, next_);
  putPod<std::int32_t>(&out, obs_dim_);
  putPod<std::int32_t>(&out, act_dim_);
  putFloats(&out, obs_);
  putFloats(&out, act_);
  putFloats(&out, rew_);
  putFloats(&out, next_obs_);
  putFloats(&out, term_);
  return out;
}

void ReplayBuffer::deserialise(const std::string& in, const std::string& where) {
  size_t pos = 0;
  const long capacity = getPod<std::int64_t>(in, &pos, where);
  const long size = getPod<std::int64_t>(in, &pos, where);
  const long next = getPod<std::int64_t>(in, &pos, where);
  const int od = getPod<std::int32_t>(in, &pos, where);
  const int ad = getPod<std::int32_t>(in, &pos, where);
  if (od != obs_dim_ || ad != act_dim_) {
    throw Error(where + ": the replay buffer holds " + std::to_string(od) + "-d observations and " +
                std::to_string(ad) + "-d actions, the agent has " + std::to_string(obs_dim_) + " and " +
                std::to_string(act_dim_));
  }
  if (size < 0 || size > capacity || next < 0 || next >= std::max(1L, capacity) || capacity != capacity_) {
    throw Error(where + ": the replay buffer's counters are inconsistent (capacity " + std::to_string(capacity) +
                ", size " + std::to_string(size) + ")");
  }
  getFloats(in, &pos, size * od, &obs_, where);
  getFloats(in, &pos, size * ad, &act_, where);
  getFloats(in, &pos, size, &rew_, where);
  getFloats(in, &pos, size * od, &next_obs_, where);
  getFloats(in, &pos, size, &term_, where);
  if (pos != in.size()) throw Error(where + ": the replay buffer has trailing bytes");
  size_ = size;
  next_ = next;
}

// ------------------------------------------------------------------ actor
namespace {
constexpr double kLogStdMin = -20, kLogStdMax = 2;  // SB3's clamp
constexpr double kSquashEpsilon = 1e-6;
}  // namespace

SquashedGaussianActorImpl::SquashedGaussianActorImpl(int observation_dim, int action_dim_,
                                                     const std::vector<int>& hidden)
    : action_dim(action_dim_) {
  trunk = register_module("trunk", learn::Mlp(observation_dim, hidden, 2 * action_dim_));
}

std::pair<torch::Tensor, torch::Tensor> SquashedGaussianActorImpl::sample(const torch::Tensor& obs) {
  const torch::Tensor out = trunk->forward(obs);
  const torch::Tensor mean = out.narrow(1, 0, action_dim);
  const torch::Tensor log_std = out.narrow(1, action_dim, action_dim).clamp(kLogStdMin, kLogStdMax);
  const torch::Tensor std = log_std.exp();
  const torch::Tensor noise = torch::randn_like(mean);
  const torch::Tensor u = mean + std * noise;
  const torch::Tensor a = torch::tanh(u);
  // log N(u; mean, std) summed over actions, minus the tanh's log-Jacobian (SB3's form)
  const torch::Tensor log_normal = -0.5 * noise.pow(2) - log_std - 0.5 * std::log(2 * M_PI);
  const torch::Tensor log_prob =
      (log_normal - torch::log(1 - a.pow(2) + kSquashEpsilon)).sum(1, /*keepdim=*/true);
  return {a, log_prob};
}

torch::Tensor SquashedGaussianActorImpl::deterministic(const torch::Tensor& obs) {
  return torch::tanh(trunk->forward(obs).narrow(1, 0, action_dim));
}

// ------------------------------------------------------------------ agent
namespace {
void copyParameters(torch::nn::Module& from, torch::nn::Module& to) {
  torch::NoGradGuard no_grad;
  auto src = from.parameters();
  auto dst = to.parameters();
  for (size_t i = 0; i < src.size(); ++i) dst[i].copy_(src[i]);
}
void polyak(torch::nn::Module& from, torch::nn::Module& to, double tau) {
  torch::NoGradGuard no_grad;
  auto src = from.parameters();
  auto dst = to.parameters();
  for (size_t i = 0; i < src.size(); ++i) dst[i].mul_(1 - tau).add_(src[i], tau);
}
std::vector<torch::Tensor> concat(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  std::vector<torch::Tensor> all = a;
  all.insert(all.end(), b.begin(), b.end());
  return all;
}
}  // namespace

torch::Tensor softCriticTarget(const torch::Tensor& rewards, const torch::Tensor& terminals,
                               const torch::Tensor& next_q1, const torch::Tensor& next_q2,
                               const torch::Tensor& next_log_prob, const torch::Tensor& alpha, double gamma) {
  return rewards + (1 - terminals) * gamma * (torch::min(next_q1, next_q2) - alpha * next_log_prob);
}

SacAgent::SacAgent(int observation_dim, int action_dim, const SacConfig& config, std::uint64_t seed)
    : obs_dim_(observation_dim),
      act_dim_(action_dim),
      config_(config),
      buffer_(config.buffer_size, observation_dim, action_dim),
      rng_(seed) {
  if (config.batch_size <= 0 || config.hidden.empty() || !(config.learning_rate > 0) || !(config.tau > 0) ||
      config.tau > 1 || !(config.gamma >= 0) || config.gamma >= 1 || !(config.initial_entropy_coef > 0)) {
    throw Error("SAC configuration out of range: " + config.toJson().dump());
  }
  torch::manual_seed(seed);
  actor_ = SquashedGaussianActor(observation_dim, action_dim, config.hidden);
  q1_ = learn::Mlp(observation_dim + action_dim, config.hidden, 1);
  q2_ = learn::Mlp(observation_dim + action_dim, config.hidden, 1);
  q1_target_ = learn::Mlp(observation_dim + action_dim, config.hidden, 1);
  q2_target_ = learn::Mlp(observation_dim + action_dim, config.hidden, 1);
  copyParameters(*q1_, *q1_target_);
  copyParameters(*q2_, *q2_target_);
  for (auto& p : q1_target_->parameters()) p.set_requires_grad(false);
  for (auto& p : q2_target_->parameters()) p.set_requires_grad(false);
  log_alpha_ = torch::full({1}, std::log(config.initial_entropy_coef)).set_requires_grad(true);
  target_entropy_ = config.target_entropy != 0 ? config.target_entropy : -static_cast<double>(action_dim);
  const auto lr = torch::optim::AdamOptions(config.learning_rate);
  actor_opt_ = std::make_unique<torch::optim::Adam>(actor_->parameters(), lr);
  critic_opt_ = std::make_unique<torch::optim::Adam>(concat(q1_->parameters(), q2_->parameters()), lr);
  alpha_opt_ = std::make_unique<torch::optim::Adam>(std::vector<torch::Tensor>{log_alpha_}, lr);
}

double SacAgent::entropyCoef() const { return std::exp(log_alpha_.item<double>()); }

std::vector<float> SacAgent::act(const std::vector<float>& observation, bool deterministic) {
  if (static_cast<int>(observation.size()) != obs_dim_) {
    throw Error("SAC: an observation of " + std::to_string(observation.size()) + " values, the agent takes " +
                std::to_string(obs_dim_));
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor obs = torch::from_blob(const_cast<float*>(observation.data()), {1, obs_dim_}).clone();
  if (!torch::isfinite(obs).all().item<bool>()) throw Error("SAC: a non-finite observation");
  const torch::Tensor a = deterministic ? actor_->deterministic(obs) : actor_->sample(obs).first;
  std::vector<float> out(a.data_ptr<float>(), a.data_ptr<float>() + act_dim_);
  for (float& v : out) {
    if (!std::isfinite(v)) throw Error("SAC: the policy produced a non-finite action");
    v = std::clamp(v, -1.f, 1.f);
  }
  return out;
}

std::vector<float> SacAgent::randomAction() {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> a(act_dim_);
  for (float& v : a) v = u(rng_);
  return a;
}

void SacAgent::observe(const std::vector<float>& o, const std::vector<float>& a, float r,
                       const std::vector<float>& o2, bool terminal) {
  if (static_cast<int>(o.size()) != obs_dim_ || static_cast<int>(o2.size()) != obs_dim_ ||
      static_cast<int>(a.size()) != act_dim_) {
    throw Error("SAC: a transition of the wrong size");
  }
  if (!std::isfinite(r)) throw Error("SAC: a non-finite reward");
  buffer_.add(o.data(), a.data(), r, o2.data(), terminal);
  ++steps_;
  if (steps_ > config_.learning_starts) last_ = update();
}

SacUpdateStats SacAgent::update() {
  const ReplayBuffer::Batch b = buffer_.sample(config_.batch_size, rng_);
  SacUpdateStats s;
  // The entropy coefficient first, on the current policy's log-probabilities (SB3's order).
  auto [pi_actions, log_prob] = actor_->sample(b.observations);
  const torch::Tensor alpha_loss = -(log_alpha_ * (log_prob.detach() + target_entropy_)).mean();
  alpha_opt_->zero_grad();
  alpha_loss.backward();
  alpha_opt_->step();
  const torch::Tensor alpha = log_alpha_.detach().exp();
  s.entropy_loss = alpha_loss.item<double>();
  s.entropy_coef = alpha.item<double>();

  torch::Tensor target;
  {
    torch::NoGradGuard no_grad;
    auto [next_a, next_log_prob] = actor_->sample(b.next_observations);
    const torch::Tensor next_in = torch::cat({b.next_observations, next_a}, 1);
    target = softCriticTarget(b.rewards, b.terminals, q1_target_->forward(next_in), q2_target_->forward(next_in),
                              next_log_prob, alpha, config_.gamma);
  }
  const torch::Tensor in = torch::cat({b.observations, b.actions}, 1);
  const torch::Tensor q1 = q1_->forward(in), q2 = q2_->forward(in);
  const torch::Tensor critic_loss = 0.5 * (torch::mse_loss(q1, target) + torch::mse_loss(q2, target));
  critic_opt_->zero_grad();
  critic_loss.backward();
  critic_opt_->step();
  s.critic_loss = critic_loss.item<double>();
  s.mean_q = q1.mean().item<double>();

  // The actor against the updated critics. The critics' weights are frozen for this pass
  // (SB3 computes their gradients and discards them: the same update, a third less work).
  const auto critic_params = concat(q1_->parameters(), q2_->parameters());
  for (auto& p : critic_params) p.set_requires_grad(false);
  const torch::Tensor pi_in = torch::cat({b.observations, pi_actions}, 1);
  const torch::Tensor q_pi = torch::min(q1_->forward(pi_in), q2_->forward(pi_in));
  const torch::Tensor actor_loss = (alpha * log_prob - q_pi).mean();
  actor_opt_->zero_grad();
  actor_loss.backward();
  actor_opt_->step();
  for (auto& p : critic_params) p.set_requires_grad(true);
  s.actor_loss = actor_loss.item<double>();

  polyak(*q1_, *q1_target_, config_.tau);
  polyak(*q2_, *q2_target_, config_.tau);
  ++updates_;
  return s;
}

// ------------------------------------------------------------------ checkpoints
namespace {
std::string archiveOf(const std::function<void(torch::serialize::OutputArchive&)>& fill) {
  torch::serialize::OutputArchive a;
  fill(a);
  std::ostringstream os;
  a.save_to(os);
  return os.str();
}
}  // namespace

void SacAgent::saveCheckpoint(const std::string& path, const nlohmann::json& extra) const {
  auto* self = const_cast<SacAgent*>(this);  // torch's archives take non-const modules
  const std::string nets = archiveOf([&](torch::serialize::OutputArchive& a) {
    torch::serialize::OutputArchive actor, q1, q2, q1t, q2t, aopt, copt, lopt;
    self->actor_->save(actor);
    self->q1_->save(q1);
    self->q2_->save(q2);
    self->q1_target_->save(q1t);
    self->q2_target_->save(q2t);
    learn::detail::saveAdam(*self->actor_opt_, &aopt);
    learn::detail::saveAdam(*self->critic_opt_, &copt);
    learn::detail::saveAdam(*self->alpha_opt_, &lopt);
    a.write("actor", actor);
    a.write("q1", q1);
    a.write("q2", q2);
    a.write("q1_target", q1t);
    a.write("q2_target", q2t);
    a.write("actor_adam", aopt);
    a.write("critic_adam", copt);
    a.write("alpha_adam", lopt);
    a.write("log_alpha", log_alpha_.detach());
  });
  std::ostringstream rng;
  rng << rng_;
  const std::string buffer = buffer_.serialise();
  nlohmann::json header = {{"type", "sac_checkpoint"},
                           {"observation_dim", obs_dim_},
                           {"action_dim", act_dim_},
                           {"config", config_.toJson()},
                           {"steps", steps_},
                           {"updates", updates_},
                           {"rng", rng.str()},
                           {"nets_bytes", nets.size()},
                           {"extra", extra}};
  learn::writeContainer(path, header, nets + buffer);
}

nlohmann::json SacAgent::loadCheckpoint(const std::string& path) {
  nlohmann::json h;
  std::string blob;
  learn::readContainer(path, &h, &blob);
  if (h.value("type", "") != "sac_checkpoint") {
    throw Error(path + " is a " + h.value("type", std::string("?")) + " file, not a SAC checkpoint");
  }
  if (h.at("observation_dim") != obs_dim_ || h.at("action_dim") != act_dim_) {
    throw Error(path + " is a checkpoint of an agent with " + h.at("observation_dim").dump() + "-d observations and " +
                h.at("action_dim").dump() + "-d actions; this one has " + std::to_string(obs_dim_) + " and " +
                std::to_string(act_dim_));
  }
  if (h.at("config") != config_.toJson()) {
    throw Error(path + " was trained with another SAC configuration: " + h.at("config").dump() + " (this run: " +
                config_.toJson().dump() + ")");
  }
  const size_t nets_bytes = h.at("nets_bytes");
  if (nets_bytes > blob.size()) throw Error(path + ": the networks are truncated");
  try {
    torch::serialize::InputArchive a;
    a.load_from(blob.data(), nets_bytes);
    torch::serialize::InputArchive actor, q1, q2, q1t, q2t, aopt, copt, lopt;
    a.read("actor", actor);
    a.read("q1", q1);
    a.read("q2", q2);
    a.read("q1_target", q1t);
    a.read("q2_target", q2t);
    a.read("actor_adam", aopt);
    a.read("critic_adam", copt);
    a.read("alpha_adam", lopt);
    actor_->load(actor);
    q1_->load(q1);
    q2_->load(q2);
    q1_target_->load(q1t);
    q2_target_->load(q2t);
    learn::detail::loadAdam(*actor_opt_, aopt);
    learn::detail::loadAdam(*critic_opt_, copt);
    learn::detail::loadAdam(*alpha_opt_, lopt);
    torch::Tensor la;
    a.read("log_alpha", la);
    torch::NoGradGuard no_grad;
    log_alpha_.copy_(la);
  } catch (const c10::Error& e) {
    throw Error(path + ": the networks do not load (" + std::string(e.what_without_backtrace()) + ")");
  }
  buffer_.deserialise(blob.substr(nets_bytes), path);
  steps_ = h.at("steps");
  updates_ = h.at("updates");
  std::istringstream rng(h.at("rng").get<std::string>());
  rng >> rng_;
  return h.value("extra", nlohmann::json::object());
}

}  // namespace modex::rl
