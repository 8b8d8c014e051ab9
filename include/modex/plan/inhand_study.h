// The in-hand experiment: pretraining the hand model in the in-hand scene,
// and the online adaptive loop of the paper (and PDDM): random episodes first,
// then iterations of [train the model (warm start) -> planner rollouts and a few
// random episodes -> append the data], one row of results per iteration.
// Everything a run needs to continue after a kill is kept in its run directory;
// it resumes at the episode where it stopped.
#pragma once
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "modex/core/dataset.h"
#include "modex/core/inhand.h"
#include "modex/learn/inhand_model.h"
#include "modex/learn/trainer.h"
#include "modex/plan/inhand_planner.h"

namespace modex::plan {

// ---------------------------------------------------------------- hand pretraining
struct InHandHandPretrainConfig {
  std::string task = "reorient8";  // whose scene (the hand is the same in all)
  long transitions = 100000;       // the authors' 100k
  int episode_steps = 50;
  int epochs = 100;
  std::uint64_t seed = 0;
  int threads = 1;
  std::string checkpoint_path;  // resumable training
};

// Random episodes of the hand alone (InHandOptions::hand_only: palm up, the
// in-hand step length), uniform muscle actions in [-1, 1] each step; state =
// the 15 fingertip coordinates, world frame. Deterministic for the seed.
TransitionSet exploreInHandHand(const InHandHandPretrainConfig& config);

// Explores and trains the hand forward model (the reach trainer, sequential
// setting, multi-step loss); its provenance says scene "inhand", the step
// length and the data. Writes it to `out_path`.
learn::TrainResult pretrainInHandHandModel(const InHandHandPretrainConfig& config, const std::string& out_path,
                                           const learn::EpochCallback& on_epoch = nullptr);

// ---------------------------------------------------------------- episodes
struct InHandEpisode {
  TransitionSet transitions;  // 21 + 39
  int steps = 0;
  bool solved = false;        // solved at some step (the authors' max_t solved_t)
  bool dropped = false;
  double reward = 0;          // the episode's sum of the paper's reward ("task reward")
  double start_cos = 0, final_cos = 0, best_cos = -1;  // cos(axis, goal axis): at reset, at the end, best on the way
  double plan_ms = 0;         // median planning time per step (planner episodes)
  std::string variant;
};

// One episode of `env` from reset(seed); `mpc` null: uniform random actions.
InHandEpisode runInHandEpisode(InHandEnv& env, InHandMpc* mpc, std::uint64_t seed, std::int32_t episode_id);

// ---------------------------------------------------------------- the online loop
struct InHandLoopConfig {
  std::string task = "reorient8";
  learn::InHandMethod method = learn::InHandMethod::kOurs;
  std::uint64_t seed = 0;
  int iterations = 200;           // the paper's
  long max_transitions = 0;       // stop before an iteration once the data reach this (0: no limit)
  int initial_random_episodes = 100;
  int planner_episodes = 40;      // per iteration (the paper's rollouts)
  int random_episodes = 8;        // per iteration, uniform actions (the authors')
  int min_episode_steps = 0;      // the authors discard and re-run shorter episodes: 20
  bool renormalise = false;       // the authors recompute the normaliser each iteration
  std::vector<int> hidden;        // empty: defaultInHandHidden
  learn::InHandTrainConfig train; // epochs 30 per iteration, horizon by method
  PlannerConfig planner = inhandPlannerConfig();
  InHandCostConfig cost;          // the paper's reward as the cost; InHandCostConfig::authors() the code's
  InHandOptions env;
  std::string hand_model_path;    // the factorized methods
  std::string run_dir;            // required: the run's state
  nlohmann::json toJson() const;  // what a run directory must match to be resumed
};

struct InHandIterationRow {
  std::string task, method;
  int iteration = 0;
  long transitions = 0;   // the data the evaluated model was trained on
  double success_rate = 0, task_reward = 0;
  std::uint64_t seed = 0;
  int episodes = 0;
  double drop_rate = 0, final_cos = 0;
  double validation_loss = 0, validation_object_error_m = 0;
  double ms_per_plan_step = 0, train_s = 0, rollout_s = 0;
  nlohmann::json toJson() const;
  static InHandIterationRow fromJson(const nlohmann::json& j);
};
std::string inhandCsvHeader();
std::string inhandCsvLine(const InHandIterationRow& row);

struct InHandProgress {
  int iteration = 0, iterations = 0;
  std::string phase;  // "random", "train", "rollouts", "done"
  int episode = 0, episodes = 0;
  long transitions = 0;
  double last_success = -1, last_reward = 0;
  double elapsed_s = 0, eta_s = -1;  // eta: of the run, from the iterations so far (-1: unknown)
};
using InHandProgressCallback = std::function<void(const InHandProgress&)>;

// Runs (or resumes) the loop; returns every iteration's row, earlier ones included.
// `stop` (optional) is polled between episodes; the run then saves and returns.
// `on_iteration` gets every row so far after each finished iteration (to write results as they come).
using InHandRowsCallback = std::function<void(const std::vector<InHandIterationRow>&)>;
std::vector<InHandIterationRow> runInHandLoop(const InHandLoopConfig& config,
                                              const InHandProgressCallback& progress = nullptr,
                                              const std::atomic<bool>* stop = nullptr,
                                              const InHandRowsCallback& on_iteration = nullptr);

// SIM+CEM on the in-hand task: the loop's planner with the simulator itself as
// the model (InHandSimDynamics), on the episodes (seeds, variants, goals) of the
// loop's first iteration; no learning. One row (iteration 0, transitions 0): the
// success the planner and cost reach with a perfect model. Resumable per episode
// in config.run_dir; `threads` rollout threads.
InHandIterationRow runInHandSimCem(const InHandLoopConfig& config, int threads,
                                   const InHandProgressCallback& progress = nullptr,
                                   const std::atomic<bool>* stop = nullptr);

// Transition sets as files (the run's data), in the model container (CRC-checked).
void saveTransitions(const std::string& path, const TransitionSet& data);
TransitionSet loadTransitions(const std::string& path);

}  // namespace modex::plan
