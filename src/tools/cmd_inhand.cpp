// `modex eval inhand` (the paper's in-hand study: the online loop per task,
// method and seed, resumable, one CSV row per iteration) and
// `modex bench plan --task T` (an in-hand MPC step's speed).
//
// Layout of --runs (default <out>/inhand_runs, not committed):
//   hand_model.modex                 the pretrained hand model (shared by the factorized runs)
//   <task>_<method>_s<seed>/         one run's state (runInHandLoop)
// and of --out (committed): inhand_cells/<run>.csv per run, inhand.csv merged.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include "child_runs.h"
#include "cli_args.h"
#include "study_cells.h"
#include "modex/core/threads.h"
#include "modex/plan/inhand_study.h"
#include "modex/ros/rehearsal_run.h"
#include "modex/ros/transition_bag.h"
#include "modex/rl/inhand_task.h"
#include "modex/rl/sac_run.h"

namespace fs = std::filesystem;

namespace modex::cli {

double medianOf(std::vector<double> v);

namespace {

bool isSimCem(const std::string& method) { return method == "sim_cem"; }

bool isSac(const std::string& method) { return method == "sac"; }

// How the authors' code runs an episode where it departs from the paper: MyoSuite's start,
// the pose never randomised, no position term in the cost, episodes under 20 steps re-run.
void applyAuthorsEpisodes(InHandOptions* env, plan::InHandCostConfig* cost, int* min_episode_steps) {
  env->start = InHandOptions::Start::kAuthors;
  env->randomise_object_pose = false;
  *cost = plan::InHandCostConfig::authors();
  *min_episode_steps = 20;
}

// The paper's and the authors' choices where they differ (../shared/reference/inhand.md).
void applyVariant(const Args& args, plan::InHandLoopConfig* c) {
  if (args.flag("authors", false)) {
    applyAuthorsEpisodes(&c->env, &c->cost, &c->min_episode_steps);
    c->train.discount = 0.98;
    c->renormalise = true;
    c->env.axis = InHandAxis::kAuthorsScaled;
  }
  const std::string start = args.get("start", c->env.start == InHandOptions::Start::kSettled ? "settled" : "authors");
  if (start != "settled" && start != "authors") throw Error("--start must be settled or authors, not '" + start + "'");
  c->env.start = start == "settled" ? InHandOptions::Start::kSettled : InHandOptions::Start::kAuthors;
}

plan::InHandLoopConfig loopConfig(const Args& args, const std::string& task, const std::string& method,
                                  std::uint64_t seed, const fs::path& runs) {
  plan::InHandLoopConfig c;
  c.task = task;
  // sim_cem and sac learn no dynamics model: the fields they share (task, options, seed) are what they use
  c.method = isSimCem(method) || isSac(method) ? learn::InHandMethod::kPddm : learn::parseInHandMethod(method);
  c.seed = seed;
  c.train = learn::defaultInHandTrainConfig(c.method);
  c.train.seed = seed;
  c.train.epochs = static_cast<int>(args.number("epochs", 30));
  c.iterations = static_cast<int>(args.number("iterations", 200));
  c.max_transitions = static_cast<long>(args.number("max-transitions", 0));
  c.initial_random_episodes = static_cast<int>(args.number("initial-episodes", 100));
  c.planner_episodes = static_cast<int>(args.number("planner-episodes", 40));
  c.random_episodes = static_cast<int>(args.number("random-episodes", 8));
  c.planner.samples = static_cast<int>(args.number("samples", c.planner.samples));
  const std::string execute = args.get("execute", c.planner.execute_mean ? "mean" : "best");
  if (execute != "mean" && execute != "best") throw Error("--execute must be mean or best, not '" + execute + "'");
  c.planner.execute_mean = execute == "mean";
  c.planner.warm_start = args.flag("warm-start", c.planner.warm_start);
  c.train.residual = args.flag("residual", true);
  c.train.velocity_input = args.flag("velocity", false);
  c.train.object_weight = args.number("object-weight", 1.0);
  applyVariant(args, &c);
  c.hand_model_path = args.get("hand-model", (runs / "hand_model.modex").string());
  c.run_dir = (runs / (task + "_" + method + "_s" + std::to_string(seed))).string();
  return c;
}

void writeCells(const fs::path& out, const std::string& run, const std::vector<plan::InHandIterationRow>& rows) {
  fs::create_directories(out / "inhand_cells");
  const fs::path p = out / "inhand_cells" / (run + ".csv"), tmp = p.string() + ".tmp";
  {
    std::ofstream f(tmp);
    f << plan::inhandCsvHeader() << "\n";
    for (const auto& r : rows) f << plan::inhandCsvLine(r) << "\n";
  }
  fs::rename(tmp, p);
}

void mergeCells(const fs::path& out) {
  if (!fs::exists(out / "inhand_cells")) return;
  MergeLock lock(out / "inhand.csv");  // cells on a cluster merge at once
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(out / "inhand_cells")) {
    if (e.path().extension() == ".csv") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  // runs merge as they finish iterations, in parallel: each writes its own file, then renames it
  const fs::path merged = out / "inhand.csv", tmp = merged.string() + "." + std::to_string(getpid()) + ".tmp";
  {
    std::ofstream f(tmp);
    f << plan::inhandCsvHeader() << "\n";
    for (const auto& p : files) {
      std::ifstream in(p);
      std::string line;
      std::getline(in, line);  // header
      while (std::getline(in, line)) {
        if (!line.empty()) f << line << "\n";
      }
    }
  }
  fs::rename(tmp, merged);
}


// SIM+CEM: the planner through the simulator itself, on the loop's first-iteration episodes.
int runSimCem(const Args& args, const plan::InHandLoopConfig& cfg, const fs::path& out) {
  const std::string run = fs::path(cfg.run_dir).filename().string();
  const int threads = checkedThreadCount(args.number("threads", 1), "--threads");
  const auto t0 = std::chrono::steady_clock::now();
  const auto row = plan::runInHandSimCem(cfg, threads, [&](const plan::InHandProgress& p) {
    std::printf("inhand %s episode=%d/%d success_so_far=%.3f elapsed_min=%.1f eta_min=%.0f\n", run.c_str(),
                p.episode, p.episodes, p.last_success, p.elapsed_s / 60, p.eta_s < 0 ? -1.0 : p.eta_s / 60);
    std::fflush(stdout);
  });
  writeCells(out, run, {row});
  mergeCells(out);
  std::printf("inhand %s row episodes=%d success_rate=%.3f task_reward=%.2f drop_rate=%.2f final_cos=%.3f "
              "ms_per_plan_step=%.0f (%.1f min this session)\n",
              run.c_str(), row.episodes, row.success_rate, row.task_reward, row.drop_rate, row.final_cos,
              row.ms_per_plan_step, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60);
  return 0;
}

// SAC on the in-hand task (the paper's model-free in-hand curve), with the authors' SAC
// settings where they depart from SB3's defaults (4_inhand_mani_rl.py: [400, 300], lr 1e-3,
// gamma 0.98; their linear learning-rate decay is not reproduced). One row per curve point:
// `transitions` = environment steps so far, success etc. over --sac-eval-episodes
// deterministic episodes (seeds 5,000,000 on: none of them trained on).
int runInHandSac(const Args& args, const plan::InHandLoopConfig& cfg, const fs::path& out) {
  const std::string run = fs::path(cfg.run_dir).filename().string();
  rl::SacConfig sac;
  sac.hidden = {400, 300};
  sac.learning_rate = args.number("rl-lr", 1e-3);
  sac.gamma = args.number("rl-gamma", 0.98);
  sac.batch_size = static_cast<int>(args.number("rl-batch", 256));
  rl::InHandRlTask task(cfg.task, cfg.env);
  rl::InHandRlTask eval_task(cfg.task, cfg.env);
  rl::SacAgent agent(task.observationDim(), task.actionDim(), sac, cfg.seed);
  rl::SacRunConfig rc;
  rc.total_steps = static_cast<long>(args.number("rl-steps", 1000000));
  rc.eval_every = static_cast<long>(args.number("rl-eval-every", 10000));
  rc.run_dir = cfg.run_dir;
  rc.seed = cfg.seed;
  const int eval_episodes = static_cast<int>(args.number("rl-eval-episodes", 20));
  // rows as they come, one JSON line each, so a killed run keeps its rows; a row whose
  // checkpoint was not written (killed in between) is dropped when the curve is known
  const fs::path rows_file = fs::path(cfg.run_dir) / "sac_rows.jsonl";
  const auto readRows = [&] {
    std::vector<plan::InHandIterationRow> rows;
    std::ifstream in(rows_file);
    for (std::string line; std::getline(in, line);) {
      if (!line.empty()) rows.push_back(plan::InHandIterationRow::fromJson(nlohmann::json::parse(line)));
    }
    return rows;
  };
  const auto publish = [&](std::vector<plan::InHandIterationRow> rows) {
    for (size_t i = 0; i < rows.size(); ++i) rows[i].iteration = static_cast<int>(i);
    writeCells(out, run, rows);
    mergeCells(out);
  };
  const auto result = rl::runSac(
      task, agent, rc,
      [&](rl::SacAgent& a, rl::CurvePoint* p) {
        const auto e = rl::evaluateInHandPolicy(
            eval_task, [&](const std::vector<float>& o) { return a.act(o, true); }, eval_episodes, 5000000);
        p->success_rate = 100 * e.success_rate;
        p->error_cm = 0;
        plan::InHandIterationRow r;
        r.task = cfg.task;
        r.method = "sac";
        r.seed = cfg.seed;
        r.transitions = a.steps();
        r.success_rate = e.success_rate;
        r.task_reward = e.task_reward;
        r.episodes = e.episodes;
        r.drop_rate = e.drop_rate;
        r.final_cos = e.final_cos;
        {
          std::ofstream o(rows_file, std::ios::app);
          o << r.toJson().dump() << "\n";
        }
        auto rows = readRows();
        publish(rows);
        std::printf("inhand %s row transitions=%ld success_rate=%.3f task_reward=%.2f drop_rate=%.2f\n",
                    run.c_str(), r.transitions, r.success_rate, r.task_reward, r.drop_rate);
      },
      [&](const std::string& line) {
        std::printf("inhand %s %s\n", run.c_str(), line.c_str());
        std::fflush(stdout);
      });
  std::vector<plan::InHandIterationRow> kept;
  for (const auto& r : readRows()) {
    for (const auto& p : result.curve) {
      if (p.steps == r.transitions) {
        kept.push_back(r);
        break;
      }
    }
  }
  publish(kept);
  std::printf("inhand %s %s at %ld steps\n", run.c_str(), result.finished ? "finished" : "stopped", agent.steps());
  return 0;
}

int runOne(const Args& args, const std::string& task, const std::string& method, std::uint64_t seed,
           const fs::path& out, const fs::path& runs) {
  torch::set_num_threads(1);
  const plan::InHandLoopConfig cfg = loopConfig(args, task, method, seed, runs);
  if (isSimCem(method)) return runSimCem(args, cfg, out);
  if (isSac(method)) return runInHandSac(args, cfg, out);
  const std::string run = fs::path(cfg.run_dir).filename().string();
  std::string last_phase;
  int last_iteration = -1;
  const auto t0 = std::chrono::steady_clock::now();
  auto progress = [&](const plan::InHandProgress& p) {
    // a line per phase change and every 10 episodes: enough to follow, short enough to keep
    if (p.phase == last_phase && p.iteration == last_iteration && p.episode % 10 != 0) return;
    last_phase = p.phase;
    last_iteration = p.iteration;
    std::printf("inhand %s iteration=%d/%d phase=%s episode=%d/%d transitions=%ld last_success=%.3f "
                "last_reward=%.2f elapsed_min=%.1f eta_min=%.0f\n",
                run.c_str(), p.iteration, p.iterations, p.phase.c_str(), p.episode, p.episodes, p.transitions,
                p.last_success, p.last_reward, p.elapsed_s / 60, p.eta_s < 0 ? -1.0 : p.eta_s / 60);
    std::fflush(stdout);
  };
  // the rows so far are written after every iteration: a killed run keeps its finished ones
  const auto rows = plan::runInHandLoop(cfg, progress, nullptr, [&](const std::vector<plan::InHandIterationRow>& rs) {
    writeCells(out, run, rs);
    mergeCells(out);
    const auto& r = rs.back();
    std::printf("inhand %s row iteration=%d transitions=%ld success_rate=%.3f task_reward=%.2f drop_rate=%.2f "
                "ms_per_plan_step=%.0f train_s=%.0f rollout_s=%.0f\n",
                run.c_str(), r.iteration, r.transitions, r.success_rate, r.task_reward, r.drop_rate,
                r.ms_per_plan_step, r.train_s, r.rollout_s);
    std::fflush(stdout);
  });
  if (!rows.empty()) writeCells(out, run, rows);
  std::printf("inhand %s finished %zu iterations in %.1f min this session\n", run.c_str(), rows.size(),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60);
  return 0;
}

}  // namespace

int evalInHand(const Args& args, char** argv) {
  const fs::path out = args.get("out", "docs/results");
  const fs::path runs = args.get("runs", (out / "inhand_runs").string());
  const auto tasks = splitList(args.get("task", "reorient8"));
  const auto methods = splitList(args.get("method", "ours,ours_end2end,pddm,pddm_msl"));
  const auto seeds = splitList(args.get("seeds", "0"));
  for (const auto& t : tasks) inhandTable().task(t);  // unknown task: refused, listing the known ones
  for (const auto& m : methods) {
    if (isSimCem(m) || isSac(m)) continue;
    try {
      learn::parseInHandMethod(m);
    } catch (const Error& e) {  // unknown: refused, listing the known ones
      throw Error(std::string(e.what()) +
                  "; or sim_cem (the planner through the simulator itself), or sac (model-free)");
    }
  }
  loopConfig(args, tasks.at(0), methods.at(0), 0, runs);  // bad options refused here, before any run starts
  fs::create_directories(runs);

  std::vector<std::string> work;  // the cells: one run each
  for (const auto& t : tasks)
    for (const auto& s : seeds)
      for (const auto& m : methods) work.push_back(t + "," + m + "," + s);
  if (listCells(args, work)) return 0;
  if (mergeOnly(args)) {
    mergeCells(out);
    std::printf("eval inhand: merged %s\n", (out / "inhand.csv").c_str());
    return 0;
  }
  const auto cell = selectedCell(args, work);
  if (args.options.count("run") || cell) {  // a child, or a cluster's cell: one run (after the hand model)
    if (args.options.count("run")) {
      const auto r = splitList(args.get("run", ""));
      return runOne(args, r.at(0), r.at(1), std::stoull(r.at(2)), out, runs);
    }
  }
  // the hand model, once, before any run needs it
  bool factorized = false;
  for (const auto& m : methods)
    factorized = factorized || (!isSimCem(m) && !isSac(m) && learn::isFactorized(learn::parseInHandMethod(m)));
  const std::string hand_path = args.get("hand-model", (runs / "hand_model.modex").string());
  if ((factorized || args.flag("pretrain-only", false)) && !fs::exists(hand_path)) {
    plan::InHandHandPretrainConfig hc;
    hc.transitions = static_cast<long>(args.number("hand-transitions", 100000));
    hc.epochs = static_cast<int>(args.number("hand-epochs", 100));
    hc.threads = checkedThreadCount(args.number("threads", 1), "--threads");
    hc.checkpoint_path = hand_path + ".ckpt";
    std::printf("inhand: pretraining the hand model (%ld random transitions, %d epochs) -> %s\n", hc.transitions,
                hc.epochs, hand_path.c_str());
    std::fflush(stdout);
    const auto t0 = std::chrono::steady_clock::now();
    const auto r = plan::pretrainInHandHandModel(hc, hand_path, [](const learn::EpochReport& e) {
      if (e.epoch % 5 == 0 || e.epoch == e.epochs) {
        std::printf("inhand hand model epoch=%d/%d validation_mse_m2=%.3g eta_min=%.1f\n", e.epoch, e.epochs,
                    e.validation_mse_m2, e.eta_s / 60);
        std::fflush(stdout);
      }
      return true;
    });
    std::printf("inhand: hand model trained in %.1f min, validation one-step RMS %.2f mm\n",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60,
                1000 * std::sqrt(r.info.training.value("validation_mse_m2", 0.0)));
    std::fflush(stdout);  // before the children fork
    if (fs::exists(hc.checkpoint_path)) fs::remove(hc.checkpoint_path);
  }

  if (args.flag("pretrain-only", false)) {
    std::printf("eval inhand: hand model %s; --pretrain-only: no runs\n", hand_path.c_str());
    return 0;
  }
  if (cell) {
    const auto r = splitList(*cell);
    const int rc = runOne(args, r.at(0), r.at(1), std::stoull(r.at(2)), out, runs);
    mergeCells(out);
    return rc;
  }
  const int jobs = static_cast<int>(args.number("jobs", 1));
  const int failures = runAsChildren(argv, "run", work, jobs);
  mergeCells(out);
  std::printf("eval inhand: %zu runs, %d failed; rows in %s\n", work.size(), failures,
              (out / "inhand.csv").c_str());
  return failures ? 1 : 0;
}

double sgemmRate(int64_t rows, int64_t k, int64_t n, int streams);  // cmd_plan.cpp

// One in-hand MPC step (CEM through the learned model), random weights: as fast as trained ones.
int benchInHandPlan(const Args& args, double) {
  const std::string task = args.get("task", "reorient8");
  inhandTable().task(task);
  const int threads = plan::checkedThreads(args.number("threads", 1), "--threads");
  const int repeats = static_cast<int>(args.number("repeats", 7));
  std::vector<std::string> methods = splitList(args.get("method", "ours,pddm"));
  InHandEnv env(task);
  const Eigen::VectorXd s = env.reset(1);
  for (const auto& name : methods) {
    const learn::InHandMethod method = learn::parseInHandMethod(name);
    learn::ModelInfo hi;  // a hand model of the right shape
    hi.kind = learn::ModelKind::kForward;
    hi.hand = "myohand";
    hi.state_dim = 15;
    hi.action_dim = 39;
    hi.hidden = {256, 256, 256, 256};
    hi.state_mean.assign(15, 0.0f);
    hi.state_std.assign(15, 0.02f);
    hi.provenance = {{"scene", "inhand"}, {"frames_per_step", 5}};
    learn::InternalModel hand(hi, learn::Mlp(hi.inputs(), hi.hidden, hi.outputs()));
    // a normaliser from random episodes, so the model's inputs look like real ones (no training)
    TransitionSet d;
    for (int e = 0; e < 12; ++e) {
      plan::InHandEpisode ep = plan::runInHandEpisode(env, nullptr, 100 + e, e);
      if (e == 0) d = ep.transitions;
      else d.append(ep.transitions);
    }
    learn::InHandTrainConfig tc = learn::defaultInHandTrainConfig(method);
    tc.epochs = 0;
    tc.horizon = 1;
    const fs::path tmp = fs::temp_directory_path() / ("modex_bench_inhand_" + std::to_string(getpid()) + ".modex");
    {
      learn::InHandLearner l0(method, task, learn::defaultInHandHidden(method, task),
                              learn::isFactorized(method) ? &hand : nullptr, tc);
      l0.train(d);
      l0.saveModel(tmp.string());
    }
    auto model = std::make_shared<learn::LearnedInHandModel>(learn::loadLearnedInHandModel(tmp.string()));
    fs::remove(tmp);
    plan::InHandMpc mpc(model, plan::inhandPlannerConfig(), {}, threads);
    std::vector<double> ms;
    for (int r = 0; r < repeats + 1; ++r) {
      plan::PlanResult p;
      mpc.act(s, env.goalPosition(), env.goalAxis(), &p);
      if (r > 0) ms.push_back(p.compute_ms);  // one warm-up
    }
    const plan::PlannerConfig pc = mpc.config();
    // rollouts: iterations x samples, plus the final mean (and best) of one sample each
    const double flops = mpc.dynamics().flopsPerStep() * pc.horizon * (static_cast<double>(pc.samples) * pc.iterations);
    const double step_ms = medianOf(ms);
    const double gflops = flops / step_ms / 1e6;
    const double sgemm = sgemmRate(pc.samples, 512, 512, threads);  // same run, right after
    std::printf("bench plan task=%s method=%s threads=%d ms_per_step=%.1f gflop_per_step=%.1f gflops=%.1f "
                "sgemm_gflops=%.1f sgemm_fraction=%.0f%% samples=%d horizon=%d iterations=%d\n",
                task.c_str(), name.c_str(), threads, step_ms, flops / 1e9, gflops, sgemm, 100 * gflops / sgemm,
                pc.samples, pc.horizon, pc.iterations);
    std::fflush(stdout);
  }
  return 0;
}

// The model at work: MPC episodes as the study's (paper's planner and cost), seeds fixed so
// that two models (or two planners) meet the same variants, goals and poses.
// The evaluation protocol of the episodes: the paper's (defaults) or the authors' code
// (`--protocol authors`: applyAuthorsEpisodes). The state's axis stays the model's own:
// it defines what the model was trained on.
struct EpisodeProtocol {
  InHandOptions env;
  plan::InHandCostConfig cost;
  int min_episode_steps = 0;
  std::string name = "paper";
};

EpisodeProtocol episodeProtocol(const Args& args) {
  EpisodeProtocol p;
  p.name = args.get("protocol", "paper");
  if (p.name == "authors") {
    applyAuthorsEpisodes(&p.env, &p.cost, &p.min_episode_steps);
  } else if (p.name != "paper") {
    throw Error("--protocol must be paper or authors, not '" + p.name + "'");
  }
  return p;
}

int runInHandEpisodes(std::shared_ptr<learn::LearnedInHandModel> model, const plan::PlannerConfig& pc,
                      const EpisodeProtocol& protocol, const std::string& task, std::uint64_t seed, int threads,
                      int episodes) {
  std::printf("MPC: CEM %d samples x horizon %d x %d iterations, %s; %s protocol\n", pc.samples, pc.horizon,
              pc.iterations, pc.warm_start ? "warm-started" : "from mean 0 every step (the authors')",
              protocol.name.c_str());
  plan::InHandMpc mpc(model, pc, protocol.cost, threads);
  InHandEnv env(task, protocol.env);
  // counted both ways: every episode (the paper's), and without the short ones the
  // authors' loop re-runs (their logged success; re-running draws other goals)
  int solved = 0, dropped = 0, kept = 0, kept_solved = 0;
  double cos_sum = 0, reward_sum = 0;
  std::vector<double> plan_ms;
  for (int e = 0; e < episodes; ++e) {
    mpc.reseed(seed * 1000 + e);
    const plan::InHandEpisode ep = plan::runInHandEpisode(env, &mpc, 900001 + seed * 1000 + e, e);
    solved += ep.solved, dropped += ep.dropped;
    const bool keep = ep.steps >= protocol.min_episode_steps;
    kept += keep, kept_solved += keep && ep.solved;
    cos_sum += ep.final_cos, reward_sum += ep.reward;
    plan_ms.push_back(ep.plan_ms);
    std::printf("  episode %d: %s after %d steps%s, start cos %.3f, final cos %.3f, reward %.2f\n", e,
                ep.solved ? "solved" : ep.dropped ? "dropped" : "-", ep.steps, keep ? "" : " (short: not kept)",
                ep.start_cos, ep.final_cos, ep.reward);
    std::fflush(stdout);
  }
  std::printf("MPC episodes: success %d / %d, dropped %d, mean final cos %.3f, mean reward %.2f, %.0f ms per plan step\n",
              solved, episodes, dropped, cos_sum / episodes, reward_sum / episodes, medianOf(plan_ms));
  if (protocol.min_episode_steps > 0) {
    std::printf("MPC episodes of %d steps or more (the authors' kept ones): success %d / %d\n",
                protocol.min_episode_steps, kept_solved, kept);
  }
  return 0;
}

// --bags: files as given; a folder stands for a rehearsal run's rotation bags, the ones its
// object model trains on (ros_bridge::objectModelBags).
static std::vector<std::string> rotationBags(const std::vector<std::string>& given) {
  std::vector<std::string> out;
  for (const std::string& g : given) {
    if (!fs::is_directory(g)) {
      out.push_back(g);
      continue;
    }
    const std::vector<std::string> run = ros_bridge::objectModelBags(g);
    if (run.empty()) throw Error("--bags " + g + ": a folder without rotation bags (explore_NNNN.bag, online_NNNN.bag)");
    out.insert(out.end(), run.begin(), run.end());
  }
  return out;
}

// `modex train inhand`: an in-hand model trained offline on recorded in-hand transitions
// (a study run's data.transitions), with its held-out errors beside those of "nothing
// moves" (next = current), one step and open loop over the planner's 7 steps.
int trainInHand(const Args& args) {
  const std::string data_path = args.get("data", ""), bags = args.get("bags", "");
  if (data_path.empty() && bags.empty() && args.get("model", "").empty()) {
    throw Error("train inhand: --data FILE (in-hand transitions, e.g. a run's data.transitions), --bags a.bag,b.bag "
                "(the XHAND rehearsal's rotation bags), or --model F --episodes N");
  }
  if (!data_path.empty() && !bags.empty()) throw Error("train inhand: --data or --bags, not both");
  const learn::InHandMethod method = learn::parseInHandMethod(args.get("method", "ours"));
  std::string task = args.get("task", "reorient8");
  const std::uint64_t seed = static_cast<std::uint64_t>(args.number("seed", 0));
  learn::InHandTrainConfig tc = learn::defaultInHandTrainConfig(method);
  tc.seed = seed;
  tc.epochs = static_cast<int>(args.number("epochs", 30));
  tc.learning_rate = args.number("lr", tc.learning_rate);
  tc.threads = plan::checkedThreads(args.number("threads", 1), "--threads");
  tc.residual = args.flag("residual", true);
  tc.velocity_input = args.flag("velocity", false);
  tc.object_weight = args.number("object-weight", 1.0);
  tc.validate();  // named before any data are read
  // the MPC episodes' planner, checked before any training
  plan::PlannerConfig pc = plan::inhandPlannerConfig();
  pc.samples = static_cast<int>(args.number("samples", pc.samples));
  pc.horizon = static_cast<int>(args.number("horizon", pc.horizon));
  pc.iterations = static_cast<int>(args.number("iterations", pc.iterations));
  pc.warm_start = args.flag("warm-start", pc.warm_start);
  pc.validate(plan::Method::kFmCem);  // ranges named in its errors
  const EpisodeProtocol protocol = episodeProtocol(args);
  const int episodes = static_cast<int>(args.number("episodes", 0));
  const std::string given = args.get("model", "");
  if (!given.empty()) {  // no training: the episodes with a model file as it is
    if (episodes <= 0) throw Error("train inhand --model: give --episodes N (the model is only run, not trained)");
    auto model = std::make_shared<learn::LearnedInHandModel>(learn::loadLearnedInHandModel(given));
    if (model->info.task != task) throw Error("train inhand --model: " + given + " is a model of " + model->info.task + ", not of --task " + task);
    return runInHandEpisodes(model, pc, protocol, task, seed, tc.threads, episodes);
  }
  // the XHAND rotation's bags as trainer_node reads them (their task rotate_<object>, 10 Hz)
  const TransitionSet data =
      !bags.empty() ? ros_bridge::readTransitionBags(rotationBags(splitList(bags))) : plan::loadTransitions(data_path);
  learn::checkInHandData(data, !bags.empty() ? "--bags" : data_path);
  const bool xhand = data.hand == "xhand";
  if (xhand) task = args.get("task", "rotate");
  if (xhand != (task.rfind("rotate", 0) == 0)) {  // as trainer_node checks it
    throw Error("train inhand: --task " + task + " does not fit " + data.hand +
                " in-hand data (the XHAND's task is rotate_<object>, the MyoHand's target2, reorient8, reorient100)");
  }
  if (xhand && episodes > 0) {
    throw Error("train inhand: --episodes runs the MyoHand's tasks; the XHAND's rotation runs through ROS (docs/real_inhand.md)");
  }
  std::unique_ptr<learn::InternalModel> hand;
  if (learn::isFactorized(method)) {
    const std::string hp = args.get("hand-model", "");
    if (hp.empty()) throw Error("train inhand: method '" + learn::inhandMethodName(method) + "' needs --hand-model");
    hand = std::make_unique<learn::InternalModel>(learn::loadModel(hp));
  }
  learn::InHandLearner learner(method, task, learn::defaultInHandHidden(method, task), hand.get(), tc, xhand ? 50 : 5,
                               data.hand);
  std::printf("train inhand: %s (%s%s, object weight %g), %zu transitions, %d epochs\n",
              learn::inhandMethodName(method).c_str(), tc.residual ? "residual" : "absolute",
              tc.velocity_input ? ", velocity input" : "", tc.object_weight, data.size(), tc.epochs);
  const learn::InHandTrainReport r = learner.train(data, false, [](int e, int n, double loss, double s) {
    if (e % 5 == 0 || e == n) std::printf("  epoch %d/%d: train loss %.4f (%.0f s)\n", e, n, loss, s);
    std::fflush(stdout);
    return true;
  });
  if (xhand) {  // the object's position is (u, v) in the image, its orientation the yaw's (cos, sin)
    std::printf("held out: object u, v %.4f of the image (nothing moves: %.4f), yaw (cos, sin) %.4f (nothing moves: "
                "%.4f); 7 steps open loop: yaw %.4f (nothing moves: %.4f); validation loss %.4f; %.0f s\n",
                r.validation_object_mae_m, r.static_object_mae_m, r.validation_axis_mae, r.static_axis_mae,
                r.validation_axis_mae_h7, r.static_axis_mae_h7, r.validation_loss, r.seconds);
  } else {
    std::printf("held out: object position %.2f mm (nothing moves: %.2f), axis %.4f (nothing moves: %.4f); "
                "7 steps open loop: axis %.4f (nothing moves: %.4f); validation loss %.4f; %.0f s\n",
                1000 * r.validation_object_mae_m, 1000 * r.static_object_mae_m, r.validation_axis_mae, r.static_axis_mae,
                r.validation_axis_mae_h7, r.static_axis_mae_h7, r.validation_loss, r.seconds);
  }
  const std::string out = args.get("out", "");
  if (!out.empty()) {
    learner.saveModel(out);
    std::printf("train inhand: model written to %s\n", out.c_str());
  }
  if (episodes <= 0) return 0;
  // loaded from its file, as the planner always is (a temporary one when --out is not given)
  const std::string file =
      out.empty() ? (fs::temp_directory_path() / ("modex_inhand_" + std::to_string(::getpid()) + ".modex")).string() : out;
  if (out.empty()) learner.saveModel(file);
  auto model = std::make_shared<learn::LearnedInHandModel>(learn::loadLearnedInHandModel(file));
  if (out.empty()) fs::remove(file);
  return runInHandEpisodes(model, pc, protocol, task, seed, tc.threads, episodes);
}

}  // namespace modex::cli
