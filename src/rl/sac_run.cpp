#include "modex/rl/sac_run.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "modex/core/error.h"

namespace fs = std::filesystem;

namespace modex::rl {

std::string curveCsvHeader() {
  return "steps,episodes,success_rate,error_cm,train_success_rate,train_return,entropy_coef,critic_loss,seconds";
}

std::string curveCsvRow(const CurvePoint& p) {
  char row[256];
  std::snprintf(row, sizeof(row), "%ld,%ld,%.1f,%.3f,%.1f,%.3f,%.5g,%.5g,%.1f", p.steps, p.episodes, p.success_rate,
                p.error_cm, p.train_success_rate, p.train_return, p.entropy_coef, p.critic_loss, p.seconds);
  return row;
}

namespace {
nlohmann::json toJson(const CurvePoint& p) {
  return {{"steps", p.steps},
          {"episodes", p.episodes},
          {"success_rate", p.success_rate},
          {"error_cm", p.error_cm},
          {"train_success_rate", p.train_success_rate},
          {"train_return", p.train_return},
          {"entropy_coef", p.entropy_coef},
          {"critic_loss", p.critic_loss},
          {"seconds", p.seconds}};
}
CurvePoint fromJson(const nlohmann::json& j) {
  CurvePoint p;
  p.steps = j.at("steps");
  p.episodes = j.at("episodes");
  p.success_rate = j.at("success_rate");
  p.error_cm = j.at("error_cm");
  p.train_success_rate = j.at("train_success_rate");
  p.train_return = j.at("train_return");
  p.entropy_coef = j.at("entropy_coef");
  p.critic_loss = j.at("critic_loss");
  p.seconds = j.at("seconds");
  return p;
}
void writeCurve(const fs::path& path, const std::vector<CurvePoint>& curve) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp);
    out << curveCsvHeader() << "\n";
    for (const auto& p : curve) out << curveCsvRow(p) << "\n";
    if (!out) throw Error("cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
}
}  // namespace

SacRunResult runSac(RlEnv& env, SacAgent& agent, const SacRunConfig& config, const CurveEval& eval,
                    const std::function<void(const std::string&)>& log, const std::atomic<bool>* stop) {
  if (config.run_dir.empty()) throw Error("a SAC run needs a directory");
  if (config.total_steps <= 0 || config.eval_every <= 0) throw Error("a SAC run needs total_steps and eval_every > 0");
  if (env.observationDim() != agent.observationDim() || env.actionDim() != agent.actionDim()) {
    throw Error("the SAC agent (" + std::to_string(agent.observationDim()) + " -> " +
                std::to_string(agent.actionDim()) + ") does not fit the task (" +
                std::to_string(env.observationDim()) + " -> " + std::to_string(env.actionDim()) + ")");
  }
  fs::create_directories(config.run_dir);
  const fs::path ckpt = fs::path(config.run_dir) / "checkpoint.modex";
  const fs::path curve_csv = fs::path(config.run_dir) / "curve.csv";
  const auto say = [&](const std::string& s) {
    if (log) log(s);
  };

  SacRunResult result;
  long episodes = 0;
  double seconds_before = 0;
  if (fs::exists(ckpt)) {
    const nlohmann::json extra = agent.loadCheckpoint(ckpt.string());
    if (extra.value("seed", -1LL) != static_cast<long long>(config.seed)) {
      throw Error(ckpt.string() + " belongs to a run of seed " + extra.value("seed", nlohmann::json()).dump() +
                  ", this run has seed " + std::to_string(config.seed));
    }
    episodes = extra.at("episodes");
    seconds_before = extra.at("seconds");
    for (const auto& j : extra.at("curve")) result.curve.push_back(fromJson(j));
    writeCurve(curve_csv, result.curve);  // drops rows written after the checkpoint
    result.resumed = true;
    say("resumed at step " + std::to_string(agent.steps()) + " (" + std::to_string(episodes) + " episodes)");
  }

  const auto t0 = std::chrono::steady_clock::now();
  auto last_log = t0;
  const auto elapsed = [&] {
    return seconds_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const long start_steps = agent.steps();
  long next_point = (agent.steps() / config.eval_every + 1) * config.eval_every;
  if (result.curve.empty() || result.curve.back().steps != agent.steps()) next_point = std::min(next_point, agent.steps());
  // training-episode statistics since the last curve point
  long window_episodes = 0, window_successes = 0;
  double window_return = 0;

  const auto takePoint = [&] {
    CurvePoint p;
    p.steps = agent.steps();
    p.episodes = episodes;
    p.train_success_rate = window_episodes ? 100.0 * window_successes / window_episodes : 0;
    p.train_return = window_episodes ? window_return / window_episodes : 0;
    p.entropy_coef = agent.entropyCoef();
    p.critic_loss = agent.lastUpdate().critic_loss;
    eval(agent, &p);
    p.seconds = elapsed();
    result.curve.push_back(p);
    nlohmann::json curve = nlohmann::json::array();
    for (const auto& c : result.curve) curve.push_back(toJson(c));
    agent.saveCheckpoint(ckpt.string(),
                         {{"seed", config.seed}, {"episodes", episodes}, {"seconds", p.seconds}, {"curve", curve}});
    writeCurve(curve_csv, result.curve);
    window_episodes = window_successes = 0;
    window_return = 0;
    char line[256];
    const double rate = (agent.steps() - start_steps) / std::max(1e-9, elapsed() - seconds_before);
    // no rate yet (the first point, taken before any step of this process): no ETA to give
    const std::string eta = rate > 0 ? std::to_string(std::lround((config.total_steps - p.steps) / rate)) + " s" : "-";
    std::snprintf(line, sizeof(line), "step %ld/%ld  eval success %.0f%%  error %.2f cm  alpha %.3g  %.0f steps/s  eta %s",
                  p.steps, config.total_steps, p.success_rate, p.error_cm, p.entropy_coef, rate, eta.c_str());
    say(line);
  };

  while (agent.steps() < config.total_steps) {
    if (agent.steps() >= next_point) {
      takePoint();
      next_point = (agent.steps() / config.eval_every + 1) * config.eval_every;
    }
    if (stop && stop->load()) {
      say("stopped at step " + std::to_string(agent.steps()) + "; the last checkpoint is at step " +
          std::to_string(result.curve.empty() ? 0 : result.curve.back().steps));
      return result;
    }
    // one episode
    std::vector<float> obs = env.reset(config.seed * 1000003ULL + static_cast<std::uint64_t>(episodes));
    double ret = 0;
    bool success = false;
    for (;;) {
      const std::vector<float> a =
          agent.steps() < agent.config().learning_starts ? agent.randomAction() : agent.act(obs, false);
      const EnvStep s = env.step(a);
      agent.observe(obs, a, s.reward, s.observation, s.terminal);
      ret += s.reward;
      obs = s.observation;
      success = success || s.success;
      if (s.terminal || s.truncated) break;
    }
    ++episodes;
    ++window_episodes;
    window_successes += success;
    window_return += ret;
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_log).count() >= config.log_every_s) {
      last_log = now;
      char line[200];
      std::snprintf(line, sizeof(line), "step %ld/%ld  episode %ld  return %.2f  alpha %.3g  critic loss %.4g",
                    agent.steps(), config.total_steps, episodes, ret, agent.entropyCoef(),
                    agent.lastUpdate().critic_loss);
      say(line);
    }
  }
  if (result.curve.empty() || result.curve.back().steps != agent.steps()) takePoint();
  result.finished = true;
  return result;
}

}  // namespace modex::rl
