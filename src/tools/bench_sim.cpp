// `modex bench sim`: mj_step/s per hand, the raw MuJoCo loop against the path
// the sim node takes each control step (validate and map the action, step,
// read fingertips and joints), measured alternately in one run.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "cli_args.h"
#include "modex/core/sim_hand.h"

namespace modex::cli {

namespace {
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

int benchSim(const Args& args) {
  std::vector<std::string> hands = {"robotiq", "allegro", "shadow", "myohand", "xhand"};
  if (args.get("hand", "all") != "all") hands = {args.get("hand", "")};
  const int control_steps = static_cast<int>(args.number("steps", 2000));
  const int repeats = static_cast<int>(args.number("repeats", 7));
  const Setting setting = parseSetting(args.get("setting", "sequential"));

  for (const auto& name : hands) {
    const auto model = SimModel::load(loadHand(name));
    SimHand node_path(model), raw(model);
    const int frames = model->description().skipFrames(setting);
    std::vector<Eigen::VectorXd> actions;
    for (int i = 0; i < control_steps; ++i) actions.push_back(node_path.randomAction());
    // the raw loop gets the same controls, mapped once beforehand
    std::vector<std::vector<double>> controls;
    for (const auto& a : actions) {
      raw.setAction(a);
      controls.emplace_back(raw.mjdata()->ctrl, raw.mjdata()->ctrl + model->mj()->nu);
    }
    const mjModel* m = model->mj();
    std::vector<double> raw_rate, node_rate;
    HandSnapshot snap;
    auto time_raw = [&](int rep) {
      raw.reset(rep);
      const auto t0 = std::chrono::steady_clock::now();
      for (int i = 0; i < control_steps; ++i) {
        std::copy(controls[i].begin(), controls[i].end(), raw.mjdata()->ctrl);
        for (int f = 0; f < frames; ++f) mj_step(m, raw.mjdata());
      }
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      raw_rate.push_back(control_steps * frames / s);
    };
    auto time_node_path = [&](int rep) {
      node_path.reset(rep);
      const auto t0 = std::chrono::steady_clock::now();
      for (int i = 0; i < control_steps; ++i) {
        node_path.setAction(actions[i]);
        node_path.controlStep(setting);
        snap = node_path.snapshot();
      }
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      node_rate.push_back(control_steps * frames / s);
    };
    for (int rep = 0; rep < repeats; ++rep) {  // alternate the order: neither side always runs first
      if (rep % 2 == 0) {
        time_raw(rep);
        time_node_path(rep);
      } else {
        time_node_path(rep);
        time_raw(rep);
      }
    }
    const double r = median(raw_rate), n = median(node_rate);
    std::printf("bench sim hand=%s setting=%s frames_per_step=%d raw_steps_per_s=%.0f node_steps_per_s=%.0f "
                "node_overhead_pct=%.1f\n",
                name.c_str(), settingName(setting).c_str(), frames, r, n, 100.0 * (r / n - 1.0));
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace modex::cli
