// `modex eval rotate-sim [--horizon 7] [--position-weight 2]`: the XHAND rotation planned through the scene itself
// (RotationSimDynamics, SIM+CEM): can the planner and the rotation cost turn the
// object about its own z with a perfect model? The diagnostic beside the real loop
// (docs/real_inhand.md), which learns its model and sees only the tracker.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "cli_args.h"
#include "modex/core/error.h"
#include "modex/core/object_scene.h"
#include "modex/core/rotation_task.h"
#include "modex/plan/inhand_planner.h"
#include "modex/plan/parallel.h"
#include "modex/render/scene_camera.h"

namespace modex::cli {

int evalRotateSim(const Args& args) {
  const std::string object = args.get("object", "cube");
  const int samples = static_cast<int>(args.number("samples", 200));
  const int steps = static_cast<int>(args.number("steps", 50));
  const int threads = plan::checkedThreads(args.number("threads", plan::hardwareThreads()), "--threads");
  std::vector<double> targets;
  for (const auto& t : splitList(args.get("targets", "15,45,90"))) {
    targets.push_back(std::stod(t) * M_PI / 180);
    checkRotationTarget(targets.back());
  }
  if (samples < 20 || steps < 1) throw Error("--samples must be >= 20 and --steps >= 1");
  if (args.number("horizon", 7) < 1) throw Error("--horizon must be >= 1");
  plan::pinMathThreads(1);
  ObjectScene scene(object);
  plan::PlannerConfig cfg = plan::inhandPlannerConfig();
  cfg.samples = samples;
  cfg.horizon = static_cast<int>(args.number("horizon", cfg.horizon));
  cfg.iterations = static_cast<int>(args.number("iterations", cfg.iterations));
  cfg.initial_variance = args.number("variance", cfg.initial_variance);
  cfg.warm_start = args.flag("warm-start", cfg.warm_start);
  cfg.validate(plan::Method::kFmCem);
  RotationCostConfig cost_cfg;
  cost_cfg.position_weight = args.number("position-weight", cost_cfg.position_weight);
  cost_cfg.validate();
  auto dyn = std::make_unique<plan::RotationSimDynamics>(&scene, 50, threads);
  plan::RotationSimDynamics* sim = dyn.get();
  const bool keep_tag = args.flag("keep-tag-in-sight", false);
  // the camera whose view of the tags is counted (and kept, with --keep-tag-in-sight):
  // a placement of config/cameras/ (or a file), default the sim camera's above the palm
  const Eigen::Vector3d eye =
      args.options.count("camera") ? render::loadPlacement(args.get("camera", ""), defaultPackageRoot()).eye
                                   : render::Placement().eye;
  if (keep_tag) sim->keepTagInSight(eye);
  plan::InHandMpc mpc(std::move(dyn), cfg);
  std::printf(
      "rotation SIM+CEM, %s: CEM %d x %d x %d on %d thread(s), variance %.2f, warm start %s, position weight %.2f, "
      "a hidden tag counted as lost %s, camera at (%.3f, %.3f, %.3f), %d steps (%.1f s) a target\n",
      object.c_str(), samples, cfg.horizon, cfg.iterations, threads, cfg.initial_variance,
      cfg.warm_start ? "true" : "false", cost_cfg.position_weight, keep_tag ? "true" : "false", eye.x(), eye.y(), eye.z(),
      steps, 0.1 * steps);
  int solved = 0;
  for (size_t k = 0; k < targets.size(); ++k) {
    scene.reset(k);
    scene.stepFrames(50);
    const Eigen::Isometry3d start = scene.objectPose();
    sim->setStart(start);
    plan::RotationCost cost(targets[k], 0.5, 0.5, cost_cfg);
    mpc.reseed(k);  // and forgets the last target's plan
    const auto t0 = std::chrono::steady_clock::now();
    double turned = 0, best = 1e9;
    int used = 0, hidden = 0;  // steps that ended with every tag out of the camera's sight
    for (; used < steps; ++used) {
      const Eigen::VectorXd s = sim->stateOf(scene.mjdata());
      turned = rotationAboutOwnZ(start, scene.objectPose());
      best = std::min(best, std::abs(angleDifference(turned, targets[k])));
      if (std::abs(angleDifference(turned, targets[k])) <= kRotationSuccessRad) break;
      const Eigen::VectorXd a = mpc.act(s, cost);
      scene.setAction(a);
      scene.stepFrames(50);
      hidden += !scene.tagInSight(scene.mjdata(), eye);
    }
    turned = rotationAboutOwnZ(start, scene.objectPose());
    const bool ok = std::abs(angleDifference(turned, targets[k])) <= kRotationSuccessRad;
    solved += ok;
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf(
        "target %5.1f deg: turned %6.1f deg after %d steps (closest %.1f deg off), %s, tag out of sight after %d of "
        "them, %.1f s a step\n",
        targets[k] * 180 / M_PI, turned * 180 / M_PI, used, best * 180 / M_PI, ok ? "solved" : "missed", hidden,
        secs / std::max(1, used));
    std::fflush(stdout);
  }
  std::printf("%s: %d / %zu within 3 degrees\n", object.c_str(), solved, targets.size());
  return 0;
}

// `modex eval rotate-reach [--object cube] [--trials 200] [--phases 2] [--seconds 1]`: how far the
// scene lets random actions turn the object (randomActionTurns, object_scene.h). Says
// whether the fingers reach the object at all: the scenes were placed by it.
int evalRotateReach(const Args& args) {
  const std::string object = args.get("object", "cube");
  const int trials = static_cast<int>(args.number("trials", 200));
  const int phases = static_cast<int>(args.number("phases", 2));
  const double seconds = args.number("seconds", 1.0);
  if (trials < 10) throw Error("--trials must be >= 10");
  ObjectScene scene(object);
  const RandomActionTurns r = randomActionTurns(scene, trials, phases, seconds);
  const auto& turns = r.turns;
  if (turns.empty()) throw Error("rotate-reach: no trial kept the " + object + " near and upright");
  auto deg = [&](double q) { return turns[static_cast<size_t>(q * (turns.size() - 1))] * 180 / M_PI; };
  auto over = [&](double d) {
    return std::count_if(turns.begin(), turns.end(), [&](double y) { return std::abs(y) > d * M_PI / 180; });
  };
  std::printf("%s (%s): %d random actions held %.2f s each, %zu / %d trials kept near and upright\n", object.c_str(),
              scene.path().c_str(), phases, seconds / phases, turns.size(), trials);
  std::printf("turn about its own z, deg: min %+.1f  p10 %+.1f  p50 %+.1f  p90 %+.1f  max %+.1f;  |turn| > 5: %ld, > 15: %ld\n",
              deg(0), deg(0.1), deg(0.5), deg(0.9), deg(1), over(5), over(15));
  return 0;
}

}  // namespace modex::cli
