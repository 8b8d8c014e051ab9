#include "modex/plan/inhand_study.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "modex/core/error.h"

namespace fs = std::filesystem;

namespace modex::plan {

namespace {
double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

// Seeds of the loop's episodes: distinct per (run seed, iteration, episode, attempt).
std::uint64_t episodeSeed(std::uint64_t run_seed, int iteration, int episode, int attempt) {
  std::uint64_t x = run_seed * 0x9E3779B97F4A7C15ULL + static_cast<std::uint64_t>(iteration + 1) * 1000003ULL +
                    static_cast<std::uint64_t>(episode) * 7919ULL + static_cast<std::uint64_t>(attempt) * 104729ULL;
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ULL;
  return x ^ (x >> 29);
}

void writeJsonAtomic(const fs::path& path, const nlohmann::json& j) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) throw Error("cannot write " + tmp.string());
    out << j.dump(1);
    out.flush();
    if (!out) throw Error("cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
}

nlohmann::json readJson(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot read " + path.string());
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw Error(path.string() + " is not valid JSON (" + e.what() + "); the run directory is damaged");
  }
}
}  // namespace

// ---------------------------------------------------------------- data files
void saveTransitions(const std::string& path, const TransitionSet& d) {
  std::string blob;
  auto put = [&](const void* p, size_t bytes) { blob.append(static_cast<const char*>(p), bytes); };
  put(d.states.data(), d.states.size() * sizeof(float));
  put(d.actions.data(), d.actions.size() * sizeof(float));
  put(d.next_states.data(), d.next_states.size() * sizeof(float));
  put(d.episodes.data(), d.episodes.size() * sizeof(std::int32_t));
  put(d.steps.data(), d.steps.size() * sizeof(std::int32_t));
  learn::writeContainer(path,
                        {{"type", "transitions"},
                         {"hand", d.hand},
                         {"setting", settingName(d.setting)},
                         {"state_dim", d.state_dim},
                         {"action_dim", d.action_dim},
                         {"rows", d.size()}},
                        blob);
}

TransitionSet loadTransitions(const std::string& path) {
  nlohmann::json h;
  std::string blob;
  learn::readContainer(path, &h, &blob);
  if (h.value("type", "") != "transitions") throw Error(path + " is not a transitions file");
  TransitionSet d;
  d.hand = h.at("hand");
  d.setting = parseSetting(h.at("setting"));
  d.state_dim = h.at("state_dim");
  d.action_dim = h.at("action_dim");
  const size_t n = h.at("rows");
  const size_t need = n * (2 * d.state_dim + d.action_dim) * sizeof(float) + 2 * n * sizeof(std::int32_t);
  if (blob.size() != need) throw Error(path + ": " + std::to_string(blob.size()) + " data bytes, expected " +
                                       std::to_string(need));
  size_t at = 0;
  auto take = [&](auto* v, size_t count) {
    v->resize(count);
    std::memcpy(v->data(), blob.data() + at, count * sizeof((*v)[0]));
    at += count * sizeof((*v)[0]);
  };
  take(&d.states, n * d.state_dim);
  take(&d.actions, n * d.action_dim);
  take(&d.next_states, n * d.state_dim);
  take(&d.episodes, n);
  take(&d.steps, n);
  d.validate(path);
  return d;
}

// ---------------------------------------------------------------- hand pretraining
TransitionSet exploreInHandHand(const InHandHandPretrainConfig& c) {
  if (c.transitions < c.episode_steps || c.episode_steps < 2) {
    throw Error("hand pretraining: need at least one episode of >= 2 steps (transitions " +
                std::to_string(c.transitions) + ", episode_steps " + std::to_string(c.episode_steps) + ")");
  }
  InHandOptions opt;
  opt.hand_only = true;
  opt.max_steps = c.episode_steps;
  InHandEnv env(c.task, opt);
  TransitionSet d;
  d.hand = "myohand";
  d.setting = Setting::kSequential;
  d.state_dim = learn::kInHandHandDim;
  d.action_dim = env.actionDim();
  d.reserve(static_cast<size_t>(c.transitions));
  std::mt19937_64 rng(c.seed * 31 + 17);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Eigen::VectorXd a(env.actionDim());
  for (int e = 0; static_cast<long>(d.size()) < c.transitions; ++e) {
    Eigen::VectorXf s = env.reset(c.seed * 1000003ULL + static_cast<std::uint64_t>(e)).head(15).cast<float>();
    for (int t = 0; t < c.episode_steps && static_cast<long>(d.size()) < c.transitions; ++t) {
      for (int i = 0; i < a.size(); ++i) a[i] = u(rng);
      const Eigen::VectorXf af = a.cast<float>();
      const Eigen::VectorXf next = env.step(a).state.head(15).cast<float>();
      d.add(e, t, s.data(), af.data(), next.data());
      s = next;
    }
  }
  return d;
}

learn::TrainResult pretrainInHandHandModel(const InHandHandPretrainConfig& c, const std::string& out_path,
                                           const learn::EpochCallback& on_epoch) {
  const auto t0 = std::chrono::steady_clock::now();
  const TransitionSet data = exploreInHandHand(c);
  const double explore_s = secondsSince(t0);
  learn::TrainConfig cfg = learn::defaultTrainConfig(learn::ModelKind::kForward, Setting::kSequential);
  cfg.epochs = c.epochs;
  cfg.seed = c.seed;
  cfg.threads = c.threads;
  cfg.checkpoint_path = c.checkpoint_path;
  const InHandOptions defaults;
  nlohmann::json prov = {{"scene", "inhand"},
                         {"task_scene", c.task},
                         {"pose", "palm up (pro_sup -1.5), the in-hand scene's relaxed start"},
                         {"frames_per_step", defaults.frames_per_step},
                         {"episode_steps", c.episode_steps},
                         {"actions", "uniform in [-1, 1], a new one each step"},
                         {"object", "none (its contacts off)"},
                         {"frame", "world (the in-hand state's)"},
                         {"seed", c.seed},
                         {"explore_seconds", explore_s}};
  learn::TrainResult r = learn::train(data, cfg, prov, on_epoch);
  learn::saveModel(out_path, r.info, r.net);
  return r;
}

// ---------------------------------------------------------------- episodes
namespace {
TransitionSet emptyInHandSet() {
  TransitionSet d;
  d.hand = "myohand";
  d.setting = Setting::kSequential;
  d.state_dim = kInHandStateDim;
  d.action_dim = 39;
  return d;
}
}  // namespace

InHandEpisode runInHandEpisode(InHandEnv& env, InHandMpc* mpc, std::uint64_t seed, std::int32_t episode_id) {
  InHandEpisode ep;
  ep.transitions = emptyInHandSet();
  Eigen::VectorXd s = env.reset(seed);
  ep.variant = env.variant();
  ep.start_cos = env.outcome().cos;
  if (mpc) mpc->reseed(seed ^ 0x5DEECE66DULL);
  std::mt19937_64 rng(seed ^ 0xA5A5A5A5ULL);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> plan_ms;
  Eigen::VectorXd a(env.actionDim());
  while (!env.done()) {
    if (mpc) {
      PlanResult r;
      a = mpc->act(s, env.goalPosition(), env.goalAxis(), &r);
      plan_ms.push_back(r.compute_ms);
    } else {
      for (int i = 0; i < a.size(); ++i) a[i] = u(rng);
    }
    const InHandStep st = env.step(a);
    const Eigen::VectorXf sf = s.cast<float>(), af = a.cast<float>(), nf = st.state.cast<float>();
    ep.transitions.add(episode_id, ep.steps, sf.data(), af.data(), nf.data());
    ++ep.steps;
    ep.reward += st.outcome.reward;
    ep.solved = ep.solved || st.outcome.solved;
    ep.dropped = st.outcome.dropped;
    ep.final_cos = st.outcome.cos;
    ep.best_cos = std::max(ep.best_cos, st.outcome.cos);
    s = st.state;
  }
  ep.plan_ms = median(plan_ms);
  return ep;
}

// ---------------------------------------------------------------- rows
nlohmann::json InHandIterationRow::toJson() const {
  return {{"task", task},
          {"method", method},
          {"iteration", iteration},
          {"transitions", transitions},
          {"success_rate", success_rate},
          {"task_reward", task_reward},
          {"seed", seed},
          {"episodes", episodes},
          {"drop_rate", drop_rate},
          {"final_cos", final_cos},
          {"validation_loss", validation_loss},
          {"validation_object_error_m", validation_object_error_m},
          {"ms_per_plan_step", ms_per_plan_step},
          {"train_s", train_s},
          {"rollout_s", rollout_s}};
}

InHandIterationRow InHandIterationRow::fromJson(const nlohmann::json& j) {
  InHandIterationRow r;
  r.task = j.at("task");
  r.method = j.at("method");
  r.iteration = j.at("iteration");
  r.transitions = j.at("transitions");
  r.success_rate = j.at("success_rate");
  r.task_reward = j.at("task_reward");
  r.seed = j.at("seed");
  r.episodes = j.at("episodes");
  r.drop_rate = j.at("drop_rate");
  r.final_cos = j.at("final_cos");
  r.validation_loss = j.at("validation_loss");
  r.validation_object_error_m = j.at("validation_object_error_m");
  r.ms_per_plan_step = j.at("ms_per_plan_step");
  r.train_s = j.at("train_s");
  r.rollout_s = j.at("rollout_s");
  return r;
}

std::string inhandCsvHeader() {
  return "task,method,iteration,transitions,success_rate,task_reward,seed,episodes,drop_rate,final_cos,"
         "validation_loss,validation_object_error_m,ms_per_plan_step,train_s,rollout_s";
}

std::string inhandCsvLine(const InHandIterationRow& r) {
  char buf[512];
  std::snprintf(buf, sizeof buf, "%s,%s,%d,%ld,%.4f,%.3f,%llu,%d,%.4f,%.4f,%.5f,%.5f,%.1f,%.1f,%.1f", r.task.c_str(),
                r.method.c_str(), r.iteration, r.transitions, r.success_rate, r.task_reward,
                static_cast<unsigned long long>(r.seed), r.episodes, r.drop_rate, r.final_cos, r.validation_loss,
                r.validation_object_error_m, r.ms_per_plan_step, r.train_s, r.rollout_s);
  return buf;
}

// ---------------------------------------------------------------- the loop
nlohmann::json InHandLoopConfig::toJson() const {
  nlohmann::json j = {{"task", task},
          {"method", learn::inhandMethodName(method)},
          {"seed", seed},
          {"initial_random_episodes", initial_random_episodes},
          {"planner_episodes", planner_episodes},
          {"random_episodes", random_episodes},
          {"min_episode_steps", min_episode_steps},
          {"renormalise", renormalise},
          {"hidden", hidden},
          {"epochs", train.epochs},
          {"batch_size", train.batch_size},
          {"learning_rate", train.learning_rate},
          {"horizon", train.horizon},
          {"discount", train.discount},
          {"planner", {{"horizon", planner.horizon}, {"samples", planner.samples}, {"elites", planner.elites},
                       {"iterations", planner.iterations}, {"beta", planner.beta}, {"warm_start", planner.warm_start},
                       {"execute_mean", planner.execute_mean}}},
          {"cost", {{"gamma", cost.gamma}, {"position_weight", cost.position_weight},
                    {"orientation_weight", cost.orientation_weight}, {"drop_weight", cost.drop_weight}}},
          {"randomise_object_pose", env.randomise_object_pose},
          {"start", env.start == InHandOptions::Start::kSettled ? "settled" : "authors"},
          {"axis", env.axis == InHandAxis::kUnit ? "unit" : "authors_scaled"}};
  // only when set: runs begun before residual nets existed (absolute ones) keep their fingerprint
  if (train.residual) j["residual"] = true;
  if (train.velocity_input) j["velocity_input"] = true;
  if (train.object_weight != 1.0) j["object_weight"] = train.object_weight;
  return j;
}

namespace {

// What a run directory holds between two episodes.
struct RunState {
  bool initial_done = false;
  int iteration = 0;
  bool trained = false;
  int episodes_done = 0;  // of the current iteration
  int next_episode_id = 0;
  long data_rows = 0;     // rows of the data file this state belongs to
  nlohmann::json train_report = nlohmann::json::object();
  nlohmann::json current = nlohmann::json::array();  // results of this iteration's episodes so far
  std::vector<InHandIterationRow> rows;
  double seconds = 0;  // work time over all sessions

  nlohmann::json toJson(const nlohmann::json& config) const {
    nlohmann::json r = nlohmann::json::array();
    for (const auto& row : rows) r.push_back(row.toJson());
    return {{"config", config},      {"initial_done", initial_done}, {"iteration", iteration},
            {"trained", trained},    {"episodes_done", episodes_done}, {"next_episode_id", next_episode_id},
            {"data_rows", data_rows},
            {"train_report", train_report}, {"current", current}, {"rows", r}, {"seconds", seconds}};
  }
  static RunState fromJson(const nlohmann::json& j) {
    RunState s;
    s.initial_done = j.at("initial_done");
    s.iteration = j.at("iteration");
    s.trained = j.at("trained");
    s.episodes_done = j.at("episodes_done");
    s.next_episode_id = j.at("next_episode_id");
    s.data_rows = j.at("data_rows");
    s.train_report = j.at("train_report");
    s.current = j.at("current");
    for (const auto& r : j.at("rows")) s.rows.push_back(InHandIterationRow::fromJson(r));
    s.seconds = j.value("seconds", 0.0);
    return s;
  }
};

// One finished episode as the run's state keeps it.
nlohmann::json episodeJson(const InHandEpisode& ep, bool planned, double seconds) {
  return {{"planned", planned},     {"solved", ep.solved},       {"dropped", ep.dropped},
          {"reward", ep.reward},     {"start_cos", ep.start_cos}, {"final_cos", ep.final_cos},
          {"best_cos", ep.best_cos}, {"steps", ep.steps},         {"plan_ms", ep.plan_ms},
          {"variant", ep.variant},   {"seconds", seconds}};
}

// A row's episode statistics, over the planner episodes of `episodes` (episodeJson's).
InHandIterationRow summariseEpisodes(const nlohmann::json& episodes) {
  InHandIterationRow row;
  std::vector<double> ms;
  for (const auto& c : episodes) {
    row.rollout_s += c.value("seconds", 0.0);
    if (!c.value("planned", false)) continue;
    ++row.episodes;
    row.success_rate += c.value("solved", false) ? 1 : 0;
    row.drop_rate += c.value("dropped", false) ? 1 : 0;
    row.task_reward += c.value("reward", 0.0);
    row.final_cos += c.value("final_cos", 0.0);
    ms.push_back(c.value("plan_ms", 0.0));
  }
  const double n = std::max(1, row.episodes);
  row.success_rate /= n;
  row.drop_rate /= n;
  row.task_reward /= n;
  row.final_cos /= n;
  row.ms_per_plan_step = median(ms);
  return row;
}

}  // namespace

std::vector<InHandIterationRow> runInHandLoop(const InHandLoopConfig& given, const InHandProgressCallback& progress,
                                              const std::atomic<bool>* stop, const InHandRowsCallback& on_iteration) {
  InHandLoopConfig cfg = given;
  if (cfg.run_dir.empty()) throw Error("in-hand loop: run_dir is required (it keeps the run's state)");
  inhandTable().task(cfg.task);  // unknown task: refused, listing the known ones
  if (cfg.hidden.empty()) cfg.hidden = learn::defaultInHandHidden(cfg.method, cfg.task);
  if (cfg.iterations < 1 || cfg.initial_random_episodes < 1 || cfg.planner_episodes < 1 || cfg.random_episodes < 0 ||
      cfg.min_episode_steps < 0 || cfg.min_episode_steps > cfg.env.max_steps) {
    throw Error("in-hand loop: iterations, initial random episodes and planner episodes must be >= 1, random "
                "episodes >= 0, min_episode_steps in [0, max_steps]");
  }
  cfg.train.validate();
  cfg.planner.validate(Method::kFmCem);
  const fs::path dir = cfg.run_dir;
  fs::create_directories(dir);
  const fs::path progress_path = dir / "progress.json", data_path = dir / "data.transitions",
                 pending_path = dir / "pending.transitions", ckpt_path = dir / "learner.ckpt",
                 model_path = dir / "model.modex";
  const nlohmann::json fingerprint = cfg.toJson();

  RunState st;
  if (fs::exists(progress_path)) {
    const nlohmann::json j = readJson(progress_path);
    if (j.value("config", nlohmann::json()) != fingerprint) {
      throw Error("run directory " + dir.string() + " belongs to another configuration (" +
                  j.value("config", nlohmann::json()).dump() + "); use another directory or delete it");
    }
    st = RunState::fromJson(j);
  }
  auto saveState = [&] { writeJsonAtomic(progress_path, st.toJson(fingerprint)); };

  // the learner: from its checkpoint, or fresh (the factorized methods on the pretrained hand model)
  std::unique_ptr<learn::InHandLearner> learner;
  if (fs::exists(ckpt_path)) {
    learner = std::make_unique<learn::InHandLearner>(learn::InHandLearner::restore(ckpt_path.string()));
  } else {
    std::unique_ptr<learn::InternalModel> hand;
    if (learn::isFactorized(cfg.method)) {
      if (cfg.hand_model_path.empty()) {
        throw Error("method '" + learn::inhandMethodName(cfg.method) + "' needs a pretrained hand model");
      }
      hand = std::make_unique<learn::InternalModel>(learn::loadModel(cfg.hand_model_path));
    }
    learner = std::make_unique<learn::InHandLearner>(cfg.method, cfg.task, cfg.hidden, hand.get(), cfg.train,
                                                     cfg.env.frames_per_step);
  }

  TransitionSet data = fs::exists(data_path) ? loadTransitions(data_path.string()) : emptyInHandSet();
  // killed after the data file was written but before the state was: the state's rows are the truth
  if (static_cast<long>(data.size()) > st.data_rows) data.truncate(static_cast<size_t>(st.data_rows));
  if (static_cast<long>(data.size()) < st.data_rows) {
    throw Error(data_path.string() + " has " + std::to_string(data.size()) + " transitions, the run's state says " +
                std::to_string(st.data_rows) + ": the run directory is damaged");
  }
  TransitionSet pending = fs::exists(pending_path) && st.episodes_done > 0 ? loadTransitions(pending_path.string())
                                                                           : emptyInHandSet();
  InHandEnv env(cfg.task, cfg.env);
  const auto session_start = std::chrono::steady_clock::now();
  const double seconds_before = st.seconds;
  auto report = [&](const std::string& phase, int episode, int episodes) {
    st.seconds = seconds_before + secondsSince(session_start);
    if (!progress) return;
    InHandProgress p;
    p.iteration = st.iteration;
    p.iterations = cfg.iterations;
    p.phase = phase;
    p.episode = episode;
    p.episodes = episodes;
    p.transitions = static_cast<long>(data.size());
    if (!st.rows.empty()) {
      p.last_success = st.rows.back().success_rate;
      p.last_reward = st.rows.back().task_reward;
    }
    p.elapsed_s = st.seconds;
    if (!st.rows.empty()) {
      double per_iteration = 0;
      for (const auto& r : st.rows) per_iteration += r.train_s + r.rollout_s;
      per_iteration /= static_cast<double>(st.rows.size());
      int left = cfg.iterations - st.iteration;
      if (cfg.max_transitions > 0) {
        const double per = static_cast<double>(data.size()) / (st.iteration + 1);
        left = std::min(left, static_cast<int>(std::ceil((cfg.max_transitions - static_cast<double>(data.size())) /
                                                         std::max(1.0, per))));
      }
      p.eta_s = per_iteration * std::max(0, left);
    }
    progress(p);
  };
  auto stopped = [&] { return stop && stop->load(); };

  // random episodes first
  if (!st.initial_done) {
    for (int e = st.episodes_done; e < cfg.initial_random_episodes; ++e) {
      if (stopped()) return st.rows;
      report("random", e, cfg.initial_random_episodes);
      InHandEpisode ep = runInHandEpisode(env, nullptr, episodeSeed(cfg.seed, -1, e, 0), st.next_episode_id++);
      pending.append(ep.transitions, "a random episode");
      st.episodes_done = e + 1;
      saveTransitions(pending_path.string(), pending);
      saveState();
    }
    data.append(pending, "the random episodes");
    saveTransitions(data_path.string(), data);
    st.data_rows = static_cast<long>(data.size());
    pending = emptyInHandSet();
    st.initial_done = true;
    st.episodes_done = 0;
    saveState();
  }

  const int per_iteration = cfg.planner_episodes + cfg.random_episodes;
  while (st.iteration < cfg.iterations &&
         (cfg.max_transitions <= 0 || static_cast<long>(data.size()) < cfg.max_transitions)) {
    if (stopped()) return st.rows;
    if (!st.trained) {
      report("train", 0, 0);
      const learn::InHandTrainReport tr = learner->train(data, cfg.renormalise && st.iteration > 0);
      learner->save(ckpt_path.string());
      learner->saveModel(model_path.string());
      st.train_report = {{"validation_loss", tr.validation_loss},
                         {"validation_object_error_m", tr.validation_object_mae_m},
                         {"seconds", tr.seconds},
                         {"transitions", data.size()}};
      st.trained = true;
      saveState();
    }
    auto model = std::make_shared<learn::LearnedInHandModel>(learn::loadLearnedInHandModel(model_path.string()));
    InHandMpc mpc(model, cfg.planner, cfg.cost);
    for (int e = st.episodes_done; e < per_iteration; ++e) {
      if (stopped()) return st.rows;
      const bool planned = e < cfg.planner_episodes;
      report("rollouts", e, per_iteration);
      const auto t0 = std::chrono::steady_clock::now();
      InHandEpisode ep;
      for (int attempt = 0;; ++attempt) {  // the authors re-run episodes shorter than min_episode_steps
        ep = runInHandEpisode(env, planned ? &mpc : nullptr, episodeSeed(cfg.seed, st.iteration, e, attempt),
                              st.next_episode_id);
        if (ep.steps >= cfg.min_episode_steps || attempt >= 20) break;
      }
      ++st.next_episode_id;
      pending.append(ep.transitions, "an episode");
      st.current.push_back(episodeJson(ep, planned, secondsSince(t0)));
      st.episodes_done = e + 1;
      saveTransitions(pending_path.string(), pending);
      saveState();
    }
    // the iteration's row: over its planner episodes
    InHandIterationRow row = summariseEpisodes(st.current);
    row.task = cfg.task;
    row.method = learn::inhandMethodName(cfg.method);
    row.iteration = st.iteration;
    row.transitions = st.train_report.value("transitions", 0L);
    row.seed = cfg.seed;
    row.validation_loss = st.train_report.value("validation_loss", 0.0);
    row.validation_object_error_m = st.train_report.value("validation_object_error_m", 0.0);
    row.train_s = st.train_report.value("seconds", 0.0);
    data.append(pending, "this iteration's episodes");
    saveTransitions(data_path.string(), data);  // before the state says the iteration is done
    st.data_rows = static_cast<long>(data.size());
    pending = emptyInHandSet();
    st.rows.push_back(row);
    st.current = nlohmann::json::array();
    st.episodes_done = 0;
    st.trained = false;
    ++st.iteration;
    saveState();
    if (on_iteration) on_iteration(st.rows);
  }
  report("done", 0, 0);
  saveState();
  return st.rows;
}

// ---------------------------------------------------------------- SIM+CEM
InHandIterationRow runInHandSimCem(const InHandLoopConfig& given, int threads, const InHandProgressCallback& progress,
                                   const std::atomic<bool>* stop) {
  InHandLoopConfig cfg = given;
  if (cfg.run_dir.empty()) throw Error("in-hand SIM+CEM: run_dir is required (it keeps the run's state)");
  inhandTable().task(cfg.task);
  if (cfg.planner_episodes < 1) throw Error("in-hand SIM+CEM: planner episodes must be >= 1");
  cfg.planner.validate(Method::kFmCem);
  const fs::path dir = cfg.run_dir, progress_path = dir / "progress.json";
  fs::create_directories(dir);
  nlohmann::json fingerprint = cfg.toJson();
  fingerprint["method"] = "sim_cem";
  for (const char* k : {"hidden", "epochs", "batch_size", "learning_rate", "horizon", "discount", "residual", "velocity_input",
                        "object_weight", "renormalise", "initial_random_episodes", "random_episodes"}) {
    fingerprint.erase(k);  // no learning: these do not change the result
  }
  nlohmann::json episodes = nlohmann::json::array();
  double seconds_before = 0;
  if (fs::exists(progress_path)) {
    const nlohmann::json j = readJson(progress_path);
    if (j.value("config", nlohmann::json()) != fingerprint) {
      throw Error("run directory " + dir.string() + " belongs to another configuration (" +
                  j.value("config", nlohmann::json()).dump() + "); use another directory or delete it");
    }
    episodes = j.at("episodes");
    seconds_before = j.value("seconds", 0.0);
  }
  InHandEnv env(cfg.task, cfg.env);
  InHandMpc mpc(std::make_unique<InHandSimDynamics>(&env, threads), cfg.planner, cfg.cost);
  const auto t_start = std::chrono::steady_clock::now();
  for (int e = static_cast<int>(episodes.size()); e < cfg.planner_episodes; ++e) {
    if (stop && stop->load()) break;
    if (progress) {
      InHandProgress p;
      p.phase = "rollouts";
      p.episode = e;
      p.episodes = cfg.planner_episodes;
      p.iterations = 1;
      p.elapsed_s = seconds_before + secondsSince(t_start);
      const double per = e > 0 ? p.elapsed_s / e : -1;
      p.eta_s = per < 0 ? -1 : per * (cfg.planner_episodes - e);
      if (!episodes.empty()) p.last_success = summariseEpisodes(episodes).success_rate;
      progress(p);
    }
    const auto t0 = std::chrono::steady_clock::now();
    // the seeds of the loop's first iteration: the same variants, goals and poses
    const InHandEpisode ep = runInHandEpisode(env, &mpc, episodeSeed(cfg.seed, 0, e, 0), e);
    episodes.push_back(episodeJson(ep, true, secondsSince(t0)));
    writeJsonAtomic(progress_path, {{"config", fingerprint},
                                    {"episodes", episodes},
                                    {"seconds", seconds_before + secondsSince(t_start)}});
  }
  InHandIterationRow row = summariseEpisodes(episodes);
  row.task = cfg.task;
  row.method = "sim_cem";
  row.seed = cfg.seed;
  return row;
}

}  // namespace modex::plan
