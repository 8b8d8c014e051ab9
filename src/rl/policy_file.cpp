#include "modex/rl/policy_file.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "modex/core/error.h"
#include "modex/learn/internal_model.h"

namespace modex::rl {

std::vector<float> SynergyMap::handAction(const std::vector<float>& a, int hand_action_dim) const {
  if (count == 0) return a;
  if (static_cast<int>(a.size()) != count + hand_action_dim) throw Error("a SAR action of the wrong length");
  const Eigen::Map<const Eigen::VectorXf> syn(a.data(), count);
  const Eigen::Map<const Eigen::VectorXf> direct(a.data() + count, hand_action_dim);
  const Eigen::VectorXf mixed = static_cast<float>(phi) * (decode * syn + offset) + (1 - static_cast<float>(phi)) * direct;
  std::vector<float> out(hand_action_dim);
  for (int k = 0; k < hand_action_dim; ++k) out[k] = std::clamp(mixed[k], -1.f, 1.f);
  return out;
}

nlohmann::json SynergyMap::toJson() const {
  if (count == 0) return {{"count", 0}};
  std::vector<float> m(decode.data(), decode.data() + decode.size());  // column-major
  std::vector<float> c(offset.data(), offset.data() + offset.size());
  return {{"count", count},   {"phi", phi},   {"rows", decode.rows()},
          {"decode", m},      {"offset", c},  {"explained_variance", explained_variance}};
}

SynergyMap SynergyMap::fromJson(const nlohmann::json& j, const std::string& where) {
  SynergyMap s;
  s.count = j.at("count");
  if (s.count == 0) return s;
  s.phi = j.at("phi");
  const int rows = j.at("rows");
  const auto m = j.at("decode").get<std::vector<float>>();
  const auto c = j.at("offset").get<std::vector<float>>();
  if (rows <= 0 || static_cast<int>(m.size()) != rows * s.count || static_cast<int>(c.size()) != rows) {
    throw Error(where + ": the synergy matrix does not match its stated size");
  }
  s.decode = Eigen::Map<const Eigen::MatrixXf>(m.data(), rows, s.count);
  s.offset = Eigen::Map<const Eigen::VectorXf>(c.data(), rows);
  s.explained_variance = j.value("explained_variance", std::vector<double>{});
  return s;
}

Policy::Policy(PolicyInfo info, SquashedGaussianActor actor) : info_(std::move(info)), actor_(std::move(actor)) {}

std::vector<float> Policy::actObservation(const std::vector<float>& obs) {
  if (static_cast<int>(obs.size()) != 2 * info_.state_dim) {
    throw Error("the policy takes " + std::to_string(2 * info_.state_dim) + " observation values, got " +
                std::to_string(obs.size()));
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor o = torch::from_blob(const_cast<float*>(obs.data()), {1, 2 * info_.state_dim}).clone();
  if (!torch::isfinite(o).all().item<bool>()) throw Error("a non-finite observation given to the policy");
  const torch::Tensor a = actor_->deterministic(o);
  std::vector<float> agent(a.data_ptr<float>(), a.data_ptr<float>() + a.numel());
  std::vector<float> hand = info_.synergies.handAction(agent, info_.action_dim);
  for (float v : hand) {
    if (!std::isfinite(v)) throw Error("the policy produced a non-finite action; nothing is executed");
  }
  return hand;
}

std::vector<float> Policy::act(const Eigen::VectorXf& tips, const Eigen::VectorXf& target) {
  const int d = info_.state_dim;
  if (tips.size() != d || target.size() != d) {
    throw Error("the policy is for " + std::to_string(d) + "-d hand states; got " + std::to_string(tips.size()) +
                " and " + std::to_string(target.size()));
  }
  std::vector<float> obs(2 * d);
  for (int k = 0; k < d; ++k) {
    obs[k] = (tips[k] - info_.obs_mean[k]) / info_.obs_std[k];
    obs[d + k] = (target[k] - info_.obs_mean[k]) / info_.obs_std[k];
  }
  return actObservation(obs);
}

void Policy::checkFor(const HandDescription& hand, Setting setting, const std::string& where) const {
  if (info_.hand != hand.name || info_.state_dim != hand.state_dim || info_.action_dim != hand.action_dim) {
    throw Error(where + " is a policy for " + info_.hand + " (" + std::to_string(info_.state_dim) + "-d state, " +
                std::to_string(info_.action_dim) + " actions), not for " + hand.name + " (" +
                std::to_string(hand.state_dim) + ", " + std::to_string(hand.action_dim) + ")");
  }
  if (info_.setting != setting) {
    throw Error(where + " is a policy for the " + settingName(info_.setting) + " setting, not " +
                settingName(setting));
  }
}

void savePolicy(const std::string& path, const PolicyInfo& info, SquashedGaussianActor& actor) {
  torch::serialize::OutputArchive a;
  actor->save(a);
  std::ostringstream os;
  a.save_to(os);
  const nlohmann::json header = {{"type", "policy"},
                                 {"method", info.method},
                                 {"hand", info.hand},
                                 {"setting", settingName(info.setting)},
                                 {"state_dim", info.state_dim},
                                 {"action_dim", info.action_dim},
                                 {"observation", "[fingertips, target fingertips], each z-scored by obs_mean/obs_std"},
                                 {"obs_mean", info.obs_mean},
                                 {"obs_std", info.obs_std},
                                 {"sac", info.sac.toJson()},
                                 {"synergies", info.synergies.toJson()},
                                 {"task", info.task},
                                 {"training", info.training},
                                 {"provenance", info.provenance}};
  learn::writeContainer(path, header, os.str());
}

Policy loadPolicy(const std::string& path) {
  nlohmann::json h;
  std::string blob;
  learn::readContainer(path, &h, &blob);
  if (h.value("type", "") != "policy") {
    throw Error(path + " is a " + h.value("type", std::string("?")) + " file, not a policy");
  }
  PolicyInfo info;
  try {
    info.method = h.at("method");
    info.hand = h.at("hand");
    info.setting = parseSetting(h.at("setting"));
    info.state_dim = h.at("state_dim");
    info.action_dim = h.at("action_dim");
    info.obs_mean = h.at("obs_mean").get<std::vector<float>>();
    info.obs_std = h.at("obs_std").get<std::vector<float>>();
    info.sac = SacConfig::fromJson(h.at("sac"));
    info.synergies = SynergyMap::fromJson(h.at("synergies"), path);
    info.task = h.value("task", nlohmann::json::object());
    info.training = h.value("training", nlohmann::json::object());
    info.provenance = h.value("provenance", nlohmann::json::object());
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": a policy header field is missing or of the wrong type (" + e.what() + ")");
  }
  if (info.state_dim <= 0 || info.action_dim <= 0 || static_cast<int>(info.obs_mean.size()) != info.state_dim ||
      static_cast<int>(info.obs_std.size()) != info.state_dim) {
    throw Error(path + ": the policy's dimensions and normaliser do not agree");
  }
  SquashedGaussianActor actor(2 * info.state_dim, info.synergies.agentActionDim(info.action_dim), info.sac.hidden);
  try {
    torch::serialize::InputArchive a;
    a.load_from(blob.data(), blob.size());
    actor->load(a);
  } catch (const c10::Error& e) {
    throw Error(path + ": the policy's weights do not load (" + std::string(e.what_without_backtrace()) + ")");
  }
  return Policy(std::move(info), actor);
}

}  // namespace modex::rl
