// `rosrun modex modex <subcommand>`: the work that needs no ROS master.
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cli_args.h"
#include "modex/gesture/check.h"
#include "modex/core/random_drive.h"
#include "modex/core/sim_hand.h"

namespace modex::cli {
int benchSim(const Args& args);
int benchTrain(const Args& args);
int explore(const Args& args);
int train(const Args& args);
int model(const Args& args);
int bag(const Args& args);
int ablationData(const Args& args);
int benchPlan(const Args& args);
int reach(const Args& args);
int evalReach(const Args& args, char** argv);
int evalAblation(const Args& args);
int gestureCommand(const Args& args);
int benchSandbox(const Args& args);
int benchSac(const Args& args);
int evalInHand(const Args& args, char** argv);
int trainInHand(const Args& args);
int evalAdaptation(const Args& args);
int evalOnlineAdaptation(const Args& args);
int evalReachUnderFaults(const Args& args);
int evalRealtime(const Args& args);
int evalRotateSim(const Args& args);
int evalRotateReach(const Args& args);
int evalRotatePredict(const Args& args);

namespace {

const char* kUsage =
    "usage: modex <subcommand> [options]\n"
    "  hands                         list the known hands and their dimensions\n"
    "  check <hand> [--seconds S] [--setting quasi_static|sequential] [--holds 1500] [--seed 1]\n"
    "                                drive the simulated hand randomly; report stability, workspace, finger bend\n"
    "  bench sim [--hand H|all] [--steps N] [--repeats R] [--setting S]\n"
    "                                mj_step/s: raw MuJoCo loop against the sim node's stepping path\n"
    "  explore --hand H --out data.bag [--setting S] [--transitions N] [--episode-length 50] [--seed K] [--threads 2]\n"
    "                                random exploration, written as a bag of modex/Transition\n"
    "  train --bags a.bag[,b.bag] --out model.modex [--kind forward|inverse] [--epochs N] [--hidden 256,256,256,256]\n"
    "        [--lr 1e-4] [--batch 64] [--horizon S] [--discount 0.95] [--validation 0.1] [--patience 10]\n"
    "        [--seed K] [--threads all cores] [--checkpoint path] [--resume false] [--recover true]\n"
    "                                train a forward or inverse model; resumes from its checkpoint\n"
    "  train inhand --data run/data.transitions | --bags a.bag,b.bag (XHAND rotation) [--method ours|ours_end2end|pddm|pddm_msl] [--hand-model H]\n"
    "        [--task reorient8] [--epochs 30] [--lr 1e-4] [--residual true] [--velocity false] [--object-weight 1] [--seed 0] [--threads 1] [--out F]\n"
    "        [--episodes N --samples 1000 --horizon 7 --iterations 3 --warm-start false --protocol paper|authors]\n"
    "        [--model F: no training, only the episodes with that model]\n"
    "                                an in-hand model on recorded in-hand data; held-out errors beside \"nothing moves\";\n"
    "                                --episodes: then N MPC episodes with it (fixed seeds), success and drops\n"
    "  model info <file>             what a model file says about itself\n"
    "  bag info <bag> | bag recover <bag> <out.bag>\n"
    "  bench train [--hand H] [--setting S] [--transitions N] [--epochs E] [--threads T] [--compare-python true]\n"
    "                                training throughput and held-out error\n"
    "  ablation data --out file.csv [--hands a,b] [--sizes 1000,3000] [--setting S] [--epochs E] [--threads T]\n"
    "                                forward-model error against data volume (the paper's Fig. 4(a))\n"
    "  bench plan [--hand H|a,b|all] [--setting S|all] [--method M|a,b|all] [--repeats R] [--naive false]\n"
    "        [--compare-python true]  (scripts/bench_python_reference.py, python3-torch: the same CEM in PyTorch)\n"
    "        [--threads 1] [--blas-threads 1]\n"
    "                                milliseconds per planning step at N planner threads (or, --threads 1,\n"
    "                                N OpenBLAS and torch threads), GFLOP/s and the same-run sgemm rate\n"
    "  bench plan --task target2|reorient8|reorient100 [--method ours,pddm] [--threads 1] [--repeats 7]\n"
    "                                an in-hand MPC step (CEM 1000 x 7 x 3 through the learned model)\n"
    "  bench sac [--hand myohand] [--setting sequential] [--threads 1] [--updates 300] [--repeats 5]\n"
    "                                SAC gradient steps/s for the hand's reach networks, acting and sim step times\n"
    "  bench sandbox [--hand allegro] [--gesture ok] [--calls 2000] [--steps 15]\n"
    "                                the cost sandbox's overhead per cost call and per gesture MPC step, one core\n"
    "  reach [--hand allegro] [--setting quasi_static] [--method modex,fm_cem] [--transitions N]\n"
    "        [--episodes E] [--max-steps K] [--epochs E] [--lr L] [--threads all cores] [--skip-frames F]\n"
    "        [--save-poses FILE (each episode's first and last pose, scripts/render_reach.sh)]\n"
    "                                explore -> train -> reach targets; prints success rate and reach error\n"
    "  eval reach [--out docs/results] [--hands a,b] [--settings S,T] [--methods m,n] [--episodes 100]\n"
    "        [--jobs 2] [--threads cores/jobs] [--transitions-qs N] [--transitions-seq N] [--epochs-qs E] [--epochs-seq E]\n"
    "        [--methods sac,sar: --rl-ratio 10 (x the cell's data) | --rl-steps N] [--rl-seed 0] [--rl-eval-every N]\n"
    "        [--rl-lr 3e-4] [--rl-batch 256] [--rl-gamma 0.99] [--rl-learning-starts 100] [--max-steps-seq 30]\n"
    "        [--slow-episodes 20]\n"
    "        [--rl-eval-episodes 20] [--sar-play 0.25] [--sar-episodes 200] [--sar-variance 0.8 | --sar-synergies K]\n"
    "        [--sar-phi 0.66] [--quick true (10k/20k transitions everywhere; config/study/reach.yaml)]\n"
    "  eval reach --check DIR [--check-episodes 10] [--methods m,n (those cells only)]\n"
    "                                rerun each model-based cell's first episodes with DIR's models; is the\n"
    "                                stored success rate in the rerun's 95 % interval? DIR/reach_check.csv\n"
    "                                the paper's Table 1 study, resumable; reach.csv and reach.md\n"
    "  eval inhand [--task reorient8|target2|reorient100[,..]] [--method ours,ours_end2end,pddm,pddm_msl]\n"
    "        [--seeds 0] [--out docs/results] [--runs DIR] [--jobs 1] [--iterations 200] [--max-transitions N]\n"
    "        [--initial-episodes 100] [--planner-episodes 40] [--random-episodes 8] [--epochs 30] [--samples 1000]\n"
    "        [--hand-model F | --hand-transitions 100000 --hand-epochs 100] [--authors true]\n"
    "        [--method sim_cem --threads 2] [--execute mean|best] [--warm-start false] [--start settled|authors]\n"
    "        [--pretrain-only true] [--residual true (the net predicts the change; false: the next state)]\n"
    "        [--method sac: --rl-steps N --rl-lr 3e-4 --rl-gamma 0.98 --rl-batch 256 --rl-eval-every N --rl-eval-episodes E]\n"
    "        [--velocity false (true: the net also sees the state's change over the previous step)]\n"
    "        [--object-weight 1 (the loss's weight on the object's dims, the fingertips' 1)]\n"
    "                                the in-hand study: online loop per task/method/seed, resumable; inhand.csv\n"
    "  eval rotate-sim [--object cube|orange|cylinder] [--targets 15,45,90] [--samples 200] [--steps 50] [--threads T]\n"
    "        [--horizon 7] [--iterations 3] [--variance 1] [--warm-start false] [--position-weight 2]\n"
    "        [--orientation-term cosine|angle (the yaw error's cost: 1 - cos, or |angle| in rad)]\n"
    "        [--max-action-change 0 (> 0: smooth plans, each step's joint targets at most that far from the last)]\n"
    "        [--keep-tag-in-sight false (true: a rollout step that hides the tag costs as a drop)]\n"
    "        [--camera tilted (config/cameras/<name>.yaml or a file: the camera whose view of the tags counts;\n"
    "        default the sim camera's, above the palm)]\n"
    "                                the XHAND rotation planned through the scene itself (SIM+CEM): what a perfect\n"
    "                                model would let the planner do (docs/real_inhand.md)\n"
    "  eval rotate-reach [--object cube|orange|cylinder] [--trials 200] [--phases 2] [--seconds 1]\n"
    "                                how far random actions turn the object in its scene (the scenes' reach)\n"
    "  eval rotate-predict [--object cube] [--state paper,tilt,full] [--episodes 240] [--test-episodes 60] [--steps 50]\n"
    "        [--explore uniform|hold|walk] [--lr 1e-4] [--method pddm (ours: --hand-model F, paper state only)]\n"
    "        [--epochs 20] [--seed 0] [--threads 1] [--test-explore MODE (the held-out episodes'; default --explore)]\n"
    "        [--residual true]\n"
    "                                the rehearsal's exploration from the ground truth, in the paper's object state\n"
    "                                and richer ones: how well a learned model predicts the object's turn\n"
    "  eval adaptation [--hand myohand,shadow,allegro] [--setting quasi_static] [--broken A,B] [--fatigue 0.8,0.6,..]\n"
    "        [--fatigue-group A,B] [--finetune-samples 1000] [--eval-samples 500] [--finetune-epochs 30]\n"
    "        [--train-transitions 10000] [--epochs E] [--model F] [--seed 0] [--out docs/results] [--threads 1]\n"
    "                                the paper's adaptation study: error before/after a fault and per fine-tune\n"
    "                                epoch; adaptation.csv, resumable per scenario\n"
    "  eval adaptation --online [--hand allegro] [--setting quasi_static] [--fatigue 0.6,0.4] [--broken A,B]\n"
    "        [--targets 400] [--fault-after 150] [--block 25] [--steps 3] [--calibration-steps 100] [--finetune-epochs 30]\n"
    "        [--finetune-learning-rate 1e-3] [--min-samples 100] [--refit-every 100] [--seed 0] [--out docs/results]\n"
    "        [--train-transitions 10000] [--epochs E]\n"
    "        [--refine-until 1000] [--fine-tune-steps 100 (in-process: a fine-tune spans at most N steps)]\n"
    "        [--through process|ros]\n"
    "                                a stream of targets, a fault after N, with and without online adaptation;\n"
    "                                adaptation_online.csv, resumable per run; --through ros: the same streams\n"
    "                                through ROS (adaptation_online.launch, sim in lockstep, planner_node ~adapt),\n"
    "                                adaptation_online_ros.csv\n"
    "  eval adaptation --reach [--hand allegro,shadow,myohand] [--setting S] [--episodes 50] [--fatigue ..]\n"
    "        [--broken A,B] [--finetune-samples 1000] [--finetune-epochs 30] [--threads 2] [--out docs/results]\n"
    "        [--seed 0] [--train-transitions 10000] [--epochs E]\n"
    "                                reach success healthy / faulty with the original models / faulty after\n"
    "                                fine-tuning; adaptation_reach.csv, resumable per scenario\n"
    "  eval realtime [--hand myohand] [--setting sequential] [--forward F --inverse I] [--episodes 30]\n"
    "        [--max-steps 50] [--real-time-factor 1] [--samples N] [--iterations K] [--threads T] [--out docs/results]\n"
    "                                reaching in real time (the hand on its own clock) beside lockstep; realtime.csv\n"
    "  eval ablation [--hand myohand] [--setting S] [--methods modex,fm_cem,sim_cem] [--episodes 30] [--threads T]\n"
    "        [--out docs/results] [--max-steps-seq 30]\n"
    "                                reach error against planning samples and CEM iterations\n"
    "  gesture [--hand allegro] [--names ok,scissors|all] [--forward fm.modex --inverse im.modex | --transitions N]\n"
    "        [--text \"a request\" --llm-url URL --llm-model M [--llm-key-env OPENAI_API_KEY] [--save name]]\n"
    "        [--llm-timeout S] [--llm-retries N] [--check-as ok (a library check for --text)] [--replace true]\n"
    "        [--library file.yaml] [--steps 3] [--bidirectional true] [--correct-offset true] [--return-to-best true]\n"
    "        [--threads all cores] [--save-poses FILE (each final pose, scripts/render_gestures.sh)] [--samples N] [--iterations K]\n"
    "                                realise gestures in sim with the quasi-static model and check their geometry\n"
    "  gesture prompt [--hand H] [--request text] [--library file.yaml]   the few-shot prompt an LLM is sent\n"
    "studies (eval reach, eval inhand, eval ablation, ablation data) on a cluster, one cell a process:\n"
    "        [--list-cells true | --cell K | --merge-only true]   (README: Studies on a cluster)\n"
    "bench train, ablation data, reach, eval reach and gesture train models: they also take train's\n"
    "        [--hidden ..] [--lr L] [--batch 64] [--horizon S] [--discount 0.95] [--validation 0.1] [--patience 10] [--seed K]\n"
    "any subcommand: --help prints this; an option not listed under it is refused\n";

// Options only the tool gives itself (a study's child processes), not listed above.
const std::map<std::string, std::vector<std::string>> kChildOptions = {{"eval reach", {"group"}},
                                                                       {"eval inhand", {"run"}}};

// The subcommands that train a model through train's options (trainConfigFrom), and the
// studies that are cut into cells: each group's options are listed once, at the end of
// kUsage, under a line naming these (keep the two in step).
const char* kTrainingSubcommands[] = {"bench train", "ablation data", "reach", "eval reach", "gesture"};
const char* kStudySubcommands[] = {"eval reach", "eval inhand", "eval ablation", "ablation data"};

// Every "--name" in a piece of the usage text.
void addOptionsIn(const std::string& text, std::set<std::string>* out) {
  for (size_t at = text.find("--"); at != std::string::npos; at = text.find("--", at + 2)) {
    size_t end = at + 2;
    while (end < text.size() && (std::isalnum(static_cast<unsigned char>(text[end])) || text[end] == '-')) ++end;
    if (end > at + 2) out->insert(text.substr(at + 2, end - at - 2));
  }
}

// The options of each subcommand, from kUsage: a line indented two spaces starts a
// subcommand's block (its name: the words before the first option, argument, '|' or the
// description's column), deeper lines continue it, a line at the margin ends it; a name
// listed twice (bench plan, eval reach, eval adaptation) takes the options of all its blocks.
std::map<std::string, std::set<std::string>> subcommandOptions() {
  std::map<std::string, std::set<std::string>> options;
  std::stringstream usage(kUsage);
  std::string current;
  for (std::string line; std::getline(usage, line);) {
    const size_t indent = line.find_first_not_of(' ');
    if (indent == std::string::npos) continue;
    if (indent == 0) {
      current = line.rfind("studies", 0) == 0 ? "(studies)" : line.rfind("bench train, ablation", 0) == 0 ? "(training)" : "";
    } else if (indent == 2) {
      std::stringstream words(line.substr(2, line.find("  ", 2) - 2));  // up to the description's column
      current.clear();
      for (std::string w; words >> w && w[0] != '[' && w[0] != '<' && w[0] != '-' && w != "|";) {
        current += (current.empty() ? "" : " ") + w;
      }
    }
    if (current.empty()) continue;
    addOptionsIn(line, &options[current]);
  }
  for (const char* name : kStudySubcommands) options[name].insert(options["(studies)"].begin(), options["(studies)"].end());
  for (const char* name : kTrainingSubcommands) options[name].insert(options["(training)"].begin(), options["(training)"].end());
  for (const auto& [name, extra] : kChildOptions) options[name].insert(extra.begin(), extra.end());
  options.erase("(studies)");
  options.erase("(training)");
  return options;
}

// The subcommand a command line names ("eval inhand", "train", ..) as kUsage lists it; empty
// when kUsage does not list it (main then says it is unknown).
std::string subcommandOf(const Args& args, const std::map<std::string, std::set<std::string>>& known) {
  if (args.words.size() >= 2 && known.count(args.words[0] + " " + args.words[1])) return args.words[0] + " " + args.words[1];
  return known.count(args.words[0]) ? args.words[0] : "";
}

// A mistyped option must not be silently ignored (a study would run for hours without it):
// an option its subcommand does not list is refused, naming the ones it takes.
void refuseUnknownOptions(const Args& args) {
  const auto known = subcommandOptions();
  const std::string sub = subcommandOf(args, known);
  if (sub.empty()) return;
  const std::set<std::string>& allowed = known.at(sub);
  for (const auto& [key, value] : args.options) {
    if (allowed.count(key)) continue;
    std::string list;
    for (const auto& o : allowed) list += (list.empty() ? "--" : ", --") + o;
    throw modex::Error("unknown option --" + key + " for `modex " + sub + "`" +
                       (allowed.empty() ? " (it takes none)" : " (it takes " + list + ")"));
  }
}

int checkOptionsOf(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    std::fprintf(stderr, "modex: error: cannot read %s\n", path.c_str());
    return 2;
  }
  int checked = 0, refused = 0;
  for (std::string line; std::getline(in, line); ++checked) {
    std::vector<std::string> parts = {"modex"};
    std::stringstream ss(line);
    for (std::string a; std::getline(ss, a, '\t');) parts.push_back(a);
    std::vector<char*> argv;
    for (auto& p : parts) argv.push_back(p.data());
    try {
      refuseUnknownOptions(Args(static_cast<int>(argv.size()), argv.data(), 1));
    } catch (const std::exception& e) {
      ++refused;
      std::printf("line %d refused: %s\n", checked + 1, e.what());
    }
  }
  std::printf("%d command lines checked, %d refused\n", checked, refused);
  return refused ? 1 : 0;
}

int hands() {
  for (const auto& name : knownHands()) {
    const auto d = loadHand(name);
    const auto m = SimModel::load(d);
    std::printf("%-8s state=%d action=%d joints=%d fingertips=%zu skip_frames(quasi_static=%d sequential=%d) "
                "threshold_cm=%.2f timestep=%g  %s\n",
                name.c_str(), d.state_dim, d.action_dim, d.joint_dim, d.fingertips.size(),
                d.skip_frames_quasi_static, d.skip_frames_sequential, 100 * d.success_threshold_m, m->timestep(),
                d.description.c_str());
  }
  return 0;
}

int check(const Args& args) {
  if (args.words.size() < 2) throw Error("check needs a hand name; known hands: see `modex hands`");
  SimHand hand(loadHand(args.words[1]));
  hand.reset(static_cast<std::uint64_t>(args.number("seed", 1)));
  const Setting setting = parseSetting(args.get("setting", "sequential"));
  const auto r = driveRandomly(hand, setting, args.number("seconds", 60));
  std::printf("check hand=%s setting=%s sim_seconds=%.1f control_steps=%ld finite=%d instabilities=%d "
              "max_tip_speed=%.3f m/s max_tip_distance=%.3f m max_joint_limit_violation=%.3f rad\n",
              args.words[1].c_str(), settingName(setting).c_str(), r.sim_seconds, r.control_steps, r.all_finite,
              r.instabilities, r.max_fingertip_speed, r.max_fingertip_distance, r.max_joint_limit_violation);
  const auto ext = r.extent();
  for (int k = 0; k < ext.size(); ++k) {
    std::printf("  %-18s extent=%.3f m  x[%+.3f %+.3f] y[%+.3f %+.3f] z[%+.3f %+.3f]\n",
                hand.description().fingertips[k].c_str(), ext[k], r.fingertip_min(k, 0), r.fingertip_max(k, 0),
                r.fingertip_min(k, 1), r.fingertip_max(k, 1), r.fingertip_min(k, 2), r.fingertip_max(k, 2));
  }
  const SettlingReport settle = measureSettling(hand.model().shared_from_this());
  std::printf("  quasi-static hold (%d frames): tips drift %.1f mm after it, start dependence %.1f mm\n",
              hand.description().skip_frames_quasi_static, 1000 * settle.drift, 1000 * settle.start_dependence);
  std::printf("  start dependence per fingertip (mm):");
  for (int k = 0; k < settle.start_dependence_per_tip.size(); ++k) {
    std::printf(" %s %.1f", hand.description().fingertips[k].c_str(), 1000 * settle.start_dependence_per_tip[k]);
  }
  std::printf("\n");
  // how far each finger bends under random actions: what gesture checks can ask of this hand
  try {
    const gesture::GestureConventions conventions = gesture::loadConventions(hand.description());
    const int holds = static_cast<int>(args.number("holds", 1500));
    SimHand probe(hand.model().shared_from_this());
    probe.reset(1);
    const int fingers = static_cast<int>(hand.description().fingertips.size());
    std::vector<double> lo(fingers, 1e9), hi(fingers, 0);
    for (int i = 0; i < holds; ++i) {
      probe.setAction(probe.randomAction());
      probe.controlStep(Setting::kQuasiStatic);
      const std::vector<double> e = gesture::fingerExtensions(conventions, probe);
      for (int f = 0; f < fingers; ++f) {
        lo[f] = std::min(lo[f], e[f]);
        hi[f] = std::max(hi[f], e[f]);
      }
    }
    std::printf("  finger extension (tip-to-base / straight) over %d random quasi-static holds:", holds);
    for (int f = 0; f < fingers; ++f) {
      std::printf(" %s %.2f-%.2f", hand.description().finger_labels[f].c_str(), lo[f], hi[f]);
    }
    std::printf("\n");
  } catch (const Error&) {
    // no gesture conventions (the Robotiq gripper): nothing to report
  }
  return r.all_finite && r.instabilities == 0 ? 0 : 1;
}

}  // namespace
}  // namespace modex::cli

int main(int argc, char** argv) {
  using namespace modex::cli;
  // scripts/check_documented_commands.py: which of a file's command lines (one a line, the
  // arguments after `modex` separated by tabs) would the option check refuse? One process
  // for all: loading the tool costs most of a second.
  if (const char* file = std::getenv("MODEX_CHECK_OPTIONS_OF")) return checkOptionsOf(file);
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  try {
    const std::string cmd = argv[1];
    Args args(argc, argv, 1);
    if (args.options.count("help") || std::find(args.words.begin(), args.words.end(), "-h") != args.words.end()) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    refuseUnknownOptions(args);
    if (cmd == "hands") return hands();
    if (cmd == "check") return check(args);
    if (cmd == "bench" && args.words.size() >= 2 && args.words[1] == "sim") return benchSim(args);
    if (cmd == "bench" && args.words.size() >= 2 && args.words[1] == "train") return benchTrain(args);
    if (cmd == "explore") return explore(args);
    if (cmd == "train" && args.words.size() >= 2 && args.words[1] == "inhand") return trainInHand(args);
    if (cmd == "train") return train(args);
    if (cmd == "model") return model(args);
    if (cmd == "bag") return bag(args);
    if (cmd == "ablation" && args.words.size() >= 2 && args.words[1] == "data") return ablationData(args);
    if (cmd == "bench" && args.words.size() >= 2 && args.words[1] == "plan") {
      // one core: OpenBLAS reads its thread count when it loads, so set it and start again
      if (!std::getenv("OPENBLAS_NUM_THREADS")) {
        setenv("OPENBLAS_NUM_THREADS", "1", 1);
        execv("/proc/self/exe", argv);
      }
      return benchPlan(args);
    }
    if (cmd == "bench" && args.words.size() >= 2 && args.words[1] == "sac") {
      if (!std::getenv("OPENBLAS_NUM_THREADS")) {  // one core, as bench plan
        setenv("OPENBLAS_NUM_THREADS", "1", 1);
        execv("/proc/self/exe", argv);
      }
      return benchSac(args);
    }
    if (cmd == "bench" && args.words.size() >= 2 && args.words[1] == "sandbox") {
      if (!std::getenv("OPENBLAS_NUM_THREADS")) {  // one core, as bench plan
        setenv("OPENBLAS_NUM_THREADS", "1", 1);
        execv("/proc/self/exe", argv);
      }
      return benchSandbox(args);
    }
    if (cmd == "reach") return reach(args);
    if (cmd == "gesture") return gestureCommand(args);
    if (cmd == "eval" && args.words.size() >= 2 && args.words[1] == "reach") return evalReach(args, argv);
    if (cmd == "eval" && args.words.size() >= 2 && args.words[1] == "ablation") return evalAblation(args);
    if (cmd == "eval" && args.words.size() >= 2 && args.words[1] == "realtime") return evalRealtime(args);
    if (cmd == "eval" && args.words.size() >= 2 && args.words[1] == "rotate-sim") return evalRotateSim(args);
    if (cmd == "eval" && args.words.size() >= 2 && args.words[1] == "rotate-reach") return evalRotateReach(args);
    if (cmd == "eval" && args.words.size() >= 2 && args.words[1] == "rotate-predict") return evalRotatePredict(args);
    if (cmd == "eval" && args.words.size() >= 2 && args.words[1] == "inhand") return evalInHand(args, argv);
    if (cmd == "eval" && args.words.size() >= 2 && args.words[1] == "adaptation") {
      if (args.flag("online", false)) return evalOnlineAdaptation(args);
      if (args.flag("reach", false)) return evalReachUnderFaults(args);
      return evalAdaptation(args);
    }
    std::fprintf(stderr, "modex: unknown subcommand '%s'\n%s", cmd.c_str(), kUsage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "modex: error: %s\n", e.what());
    return 1;
  }
}
