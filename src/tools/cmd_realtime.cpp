// `modex eval realtime`: reaching in real time against reaching in lockstep, on the
// same targets and models. Lockstep: plan, step the simulator once, plan again (the
// simulator waits for the planner). Real time: the simulated hand steps itself every
// control period (ThreadedSimHand, the period divided by --real-time-factor) and
// plan::reachRealtime sends the latest plan's action at its time index every
// period, as planner_node ~mode realtime does. One row per mode to
// <out>/realtime.csv.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "cli_args.h"
#include "modex/core/explore.h"
#include "modex/plan/parallel.h"
#include "modex/plan/realtime_mpc.h"
#include "modex/plan/reach_eval.h"

namespace fs = std::filesystem;

namespace modex::cli {

int evalRealtime(const Args& args) {
  const HandDescription hand = loadHand(args.get("hand", "myohand"));
  const Setting setting = parseSetting(args.get("setting", "sequential"));
  const fs::path out = args.get("out", "docs/results");
  const std::string stem = (out / "models" / ("online_" + hand.name + "_" + settingName(setting))).string();
  const std::string fwd = args.get("forward", stem + "_forward_s0.modex");
  const std::string inv = args.get("inverse", stem + "_inverse_s0.modex");
  for (const auto& f : {fwd, inv}) {
    if (!fs::exists(f)) {
      throw Error("no model " + f + ": give --forward and --inverse, or make them with `modex eval adaptation --reach "
                  "--hand " + hand.name + " --setting " + settingName(setting) + "`");
    }
  }
  const int episodes = static_cast<int>(args.number("episodes", 30));
  const int max_steps = static_cast<int>(args.number("max-steps", setting == Setting::kQuasiStatic ? 5 : 50));
  const double factor = args.number("real-time-factor", 1.0);
  const int threads = plan::checkedThreads(args.number("threads", plan::hardwareThreads()), "--threads");
  if (episodes < 1 || max_steps < 1 || !(factor > 0) || factor > 100) {
    throw Error("--episodes and --max-steps must be >= 1, --real-time-factor in (0, 100]");
  }
  plan::pinMathThreads(1);  // the planner's threads each run one GEMM stream
  plan::ModelSet models;
  models.simulator = SimModel::load(hand);
  models.forward = std::make_shared<learn::InternalModel>(learn::loadModel(fwd));
  models.inverse = std::make_shared<learn::InternalModel>(learn::loadModel(inv));
  plan::PlannerConfig pc = plan::PlannerConfig::defaults(setting, hand.name);
  pc.threads = threads;
  pc.samples = static_cast<int>(args.number("samples", pc.samples));  // fewer: a faster, coarser plan
  pc.iterations = static_cast<int>(args.number("iterations", pc.iterations));
  ExploreConfig e;
  e.setting = setting;
  e.transitions = std::max(500, 20 * episodes);
  e.seed = 2;  // held out: neither model's training data (seed 0)
  const std::vector<torch::Tensor> targets = plan::drawTargets(explore(models.simulator, e), episodes, 3);
  const double period = hand.skipFrames(setting) * models.simulator->mj()->opt.timestep / factor;

  fs::create_directories(out);
  const fs::path csv = out / "realtime.csv";
  if (fs::exists(csv)) {  // an older header: start the file anew rather than mix columns
    std::ifstream in(csv);
    std::string header;
    std::getline(in, header);
    if (header.find(",samples,iterations") == std::string::npos) fs::remove(csv);
  }
  if (!fs::exists(csv)) {
    std::ofstream(csv) << "hand,setting,mode,real_time_factor,control_period_ms,episodes,success,error_mm,"
                          "median_plan_ms,replans_per_s,median_plan_age_ms,deadline_miss_fraction,threads,samples,iterations\n";
  }
  SimHand sim(models.simulator);
  for (const std::string mode : {"lockstep", "realtime"}) {
    plan::ReachPlanner planner(hand, setting, plan::Method::kModex, pc, models);
    double success = 0, error = 0, replans_per_s = 0;
    long commands = 0, misses = 0;
    std::vector<double> plan_ms, ages;
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < episodes; ++k) {
      plan::startEpisode(sim, setting, static_cast<std::uint64_t>(k));
      if (mode == "lockstep") {
        plan::SimEnvironment env(&sim, setting);
        plan::MpcConfig mpc;
        mpc.max_steps = max_steps;
        mpc.success_threshold_m = hand.success_threshold_m;
        const plan::MpcResult r = planner.reach(env, targets[k], mpc);
        success += r.success;
        error += r.final_error_m;
        plan_ms.insert(plan_ms.end(), r.step_ms.begin(), r.step_ms.end());
      } else {
        plan::ThreadedSimHand clocked(&sim, setting, period);
        plan::RealtimeConfig rc;
        rc.control_period_s = period;
        rc.max_steps = max_steps;
        const plan::RealtimeResult r = plan::reachRealtime(planner, clocked, targets[k], hand.success_threshold_m, rc);
        success += r.success;
        error += r.final_error_m;
        plan_ms.push_back(r.stats.median_plan_ms);
        ages.push_back(r.stats.median_plan_age_ms);
        replans_per_s += r.stats.replans_per_s;
        commands += r.stats.commands;
        misses += r.stats.deadline_misses;
      }
    }
    auto median = [](std::vector<double> v) {
      if (v.empty()) return 0.0;
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    };
    const double miss_fraction = commands > 0 ? static_cast<double>(misses) / commands : 0;
    char buf[512];
    std::snprintf(buf, sizeof buf, "%s,%s,%s,%.3f,%.2f,%d,%.3f,%.2f,%.2f,%.1f,%.1f,%.4f,%d,%d,%d", hand.name.c_str(),
                  settingName(setting).c_str(), mode.c_str(), factor, 1000 * period, episodes, success / episodes,
                  1000 * error / episodes, median(plan_ms), mode == "realtime" ? replans_per_s / episodes : 0.0,
                  median(ages), miss_fraction, threads, pc.samples, pc.iterations);
    std::ofstream(csv, std::ios::app) << buf << "\n";
    std::printf("eval realtime %s %s %s: success %.0f %%, error %.1f mm, plan %.1f ms (median)%s (%.1f min)\n",
                hand.name.c_str(), settingName(setting).c_str(), mode.c_str(), 100 * success / episodes,
                1000 * error / episodes, median(plan_ms),
                mode == "realtime"
                    ? (", " + std::to_string(replans_per_s / episodes) + " replans/s, plan age " +
                       std::to_string(median(ages)) + " ms, " + std::to_string(100 * miss_fraction) +
                       " % of commands late, control period " + std::to_string(1000 * period) + " ms")
                          .c_str()
                    : "",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace modex::cli
