// `modex eval rotate-sim [--horizon 7] [--position-weight 2] [--orientation-term cosine|angle]`: the XHAND rotation planned through the scene itself
// (RotationSimDynamics, SIM+CEM): can the planner and the rotation cost turn the
// object about its own z with a perfect model? The diagnostic beside the real loop
// (docs/real_inhand.md), which learns its model and sees only the tracker.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

#include "cli_args.h"
#include "modex/core/error.h"
#include "modex/core/object_scene.h"
#include "modex/core/rotation_data.h"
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
  cost_cfg.orientation_term = orientationTermNamed(args.get("orientation-term", "cosine"));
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
  const double max_change = args.number("max-action-change", 0);
  if (max_change != 0) mpc.limitActionChange(max_change);  // its range named in the error
  std::printf(
      "rotation SIM+CEM, %s: CEM %d x %d x %d on %d thread(s), variance %.2f, warm start %s, position weight %.2f, "
      "orientation term %s, "
      "a hidden tag counted as lost %s, camera at (%.3f, %.3f, %.3f), %d steps (%.1f s) a target%s\n",
      object.c_str(), samples, cfg.horizon, cfg.iterations, threads, cfg.initial_variance,
      cfg.warm_start ? "true" : "false", cost_cfg.position_weight, orientationTermName(cost_cfg.orientation_term), keep_tag ? "true" : "false", eye.x(), eye.y(), eye.z(),
      steps, 0.1 * steps,
      max_change > 0 ? (", actions change at most " + std::to_string(max_change).substr(0, 4) + " a step").c_str() : "");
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


namespace {
// Open-loop predictions of a learned in-hand model on held-out exploration: over one
// step and over the planner's 7, the object's predicted turn against its true one,
// and "nothing moves" (a predicted turn of 0) beside it. Degrees.
struct TurnErrors {
  long windows = 0;
  double model_1 = 0, still_1 = 0;    // one step: mean |predicted - true turn|, mean |true turn|
  double model_7 = 0, still_7 = 0;    // 7 steps open loop, the same
  long moving = 0;                     // 7-step windows whose true turn is past 5 degrees
  double model_7_moving = 0, still_7_moving = 0;
  double r2_7 = 0;                     // 1 - SSE / SST of the 7-step turn (0: no better than its mean)
};

TurnErrors turnErrors(learn::LearnedInHandModel& model, const TransitionSet& test) {
  constexpr int kHorizon = 7;
  const int sd = test.state_dim, ad = test.action_dim;
  const int ob = model.info.layout().orientation_begin;
  auto yawOf = [&](const float* s) { return std::atan2(s[ob + 1], s[ob]); };
  torch::NoGradGuard no_grad;
  TurnErrors r;
  const auto n = static_cast<int64_t>(test.size());
  {  // one step, every pair
    const torch::Tensor s = torch::from_blob(const_cast<float*>(test.states.data()), {n, sd}, torch::kFloat32);
    const torch::Tensor a = torch::from_blob(const_cast<float*>(test.actions.data()), {n, ad}, torch::kFloat32);
    const torch::Tensor p = model.predictNext(s, a).contiguous();
    for (int64_t i = 0; i < n; ++i) {
      const double y0 = yawOf(&test.states[i * sd]), truth = angleDifference(yawOf(&test.next_states[i * sd]), y0);
      const double pred = angleDifference(yawOf(p.data_ptr<float>() + i * sd), y0);
      r.model_1 += std::abs(pred - truth) * 180 / M_PI;
      r.still_1 += std::abs(truth) * 180 / M_PI;
    }
    r.model_1 /= static_cast<double>(n);
    r.still_1 /= static_cast<double>(n);
  }
  const std::vector<size_t> starts = windowStarts(test, kHorizon);
  const auto w = static_cast<int64_t>(starts.size());
  if (w == 0) throw Error("rotate-predict: no held-out window of 7 steps inside one episode");
  torch::Tensor s = torch::empty({w, sd});
  for (int64_t i = 0; i < w; ++i) std::copy_n(&test.states[starts[i] * sd], sd, s.data_ptr<float>() + i * sd);
  for (int t = 0; t < kHorizon; ++t) {
    torch::Tensor a = torch::empty({w, ad});
    for (int64_t i = 0; i < w; ++i) std::copy_n(&test.actions[(starts[i] + t) * ad], ad, a.data_ptr<float>() + i * ad);
    s = model.predictNext(s, a).contiguous();
  }
  std::vector<double> truth(w), pred(w);
  double mean = 0;
  for (int64_t i = 0; i < w; ++i) {
    const double y0 = yawOf(&test.states[starts[i] * sd]);
    truth[i] = angleDifference(yawOf(&test.next_states[(starts[i] + kHorizon - 1) * sd]), y0) * 180 / M_PI;
    pred[i] = angleDifference(yawOf(s.data_ptr<float>() + i * sd), y0) * 180 / M_PI;
    mean += truth[i] / static_cast<double>(w);
  }
  double sse = 0, sst = 0;
  for (int64_t i = 0; i < w; ++i) {
    const double e = std::abs(pred[i] - truth[i]);
    r.model_7 += e;
    r.still_7 += std::abs(truth[i]);
    sse += e * e;
    sst += (truth[i] - mean) * (truth[i] - mean);
    if (std::abs(truth[i]) > 5) {
      ++r.moving;
      r.model_7_moving += e;
      r.still_7_moving += std::abs(truth[i]);
    }
  }
  r.windows = w;
  r.model_7 /= static_cast<double>(w);
  r.still_7 /= static_cast<double>(w);
  if (r.moving > 0) {
    r.model_7_moving /= static_cast<double>(r.moving);
    r.still_7_moving /= static_cast<double>(r.moving);
  }
  r.r2_7 = sst > 0 ? 1 - sse / sst : 0;
  return r;
}
}  // namespace

// `modex eval rotate-predict [--object cube] [--state paper,tilt,full] [--episodes 240] [--test-episodes 60]
// [--method pddm] [--epochs 20]`: explores the object scene as the rehearsal does, records the
// ground truth in each object state (rotation_data.h), trains the in-hand learner on it and
// reports how well it predicts the object's turn on held-out episodes beside "nothing moves".
// The question: is the paper's state enough to learn how the fingers turn the object?
int evalRotatePredict(const Args& args) {
  const std::string object = args.get("object", "cube");
  const learn::InHandMethod method = learn::parseInHandMethod(args.get("method", "pddm"));
  RotationExploration train_e, test_e;
  train_e.episodes = static_cast<int>(args.number("episodes", 240));
  test_e.episodes = static_cast<int>(args.number("test-episodes", 60));
  train_e.steps = test_e.steps = static_cast<int>(args.number("steps", 50));
  train_e.seed = static_cast<std::uint64_t>(args.number("seed", 0));
  test_e.seed = train_e.seed + 1000000;  // episodes none of the training saw
  train_e.mode = args.get("explore", "uniform");
  test_e.mode = args.get("test-explore", train_e.mode);  // e.g. smooth sequences, as a planner's, held out
  learn::InHandTrainConfig tc = learn::defaultInHandTrainConfig(method);
  tc.seed = train_e.seed;
  tc.epochs = static_cast<int>(args.number("epochs", 20));
  tc.learning_rate = args.number("lr", tc.learning_rate);
  tc.threads = plan::checkedThreads(args.number("threads", 1), "--threads");
  tc.residual = args.flag("residual", true);
  tc.validate();
  std::vector<RotationObjectState> states;
  for (const auto& name : splitList(args.get("state", "paper,tilt,full"))) states.push_back(parseRotationObjectState(name));
  std::unique_ptr<learn::InternalModel> hand;
  if (learn::isFactorized(method)) {
    for (auto st : states) {
      if (st != RotationObjectState::kPaper) {
        throw Error("rotate-predict: --method " + learn::inhandMethodName(method) +
                    " runs on the paper's state only (its hand model is the rehearsal's xhand one); use pddm for " +
                    rotationObjectStateName(st));
      }
    }
    const std::string hp = args.get("hand-model", "");
    if (hp.empty()) throw Error("rotate-predict: --method " + learn::inhandMethodName(method) + " needs --hand-model");
    hand = std::make_unique<learn::InternalModel>(learn::loadModel(hp));
  }
  ObjectScene scene(object);
  const std::string task = "rotate_" + object;
  std::printf("rotate-predict %s: %d training and %d held-out episodes of %d steps (0.1 s), exploration %s (held out: %s), "
              "%s, %d epochs, lr %g\n", object.c_str(), train_e.episodes, test_e.episodes, train_e.steps,
              train_e.mode.c_str(), test_e.mode.c_str(), learn::inhandMethodName(method).c_str(), tc.epochs,
              tc.learning_rate);
  for (const RotationObjectState st : states) {
    const auto t0 = std::chrono::steady_clock::now();
    const TransitionSet data = exploreObjectScene(scene, st, train_e), test = exploreObjectScene(scene, st, test_e);
    const double explore_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    learn::InHandLearner learner(method, task, learn::defaultInHandHidden(method, task), hand.get(), tc, 50, data.hand);
    const learn::InHandTrainReport rep = learner.train(data, false, [](int e, int n, double loss, double secs) {
      if (e % 5 == 0 || e == n) std::printf("  epoch %d/%d: train loss %.4f (%.0f s)\n", e, n, loss, secs);
      std::fflush(stdout);
      return true;
    });
    const std::string file = (std::filesystem::temp_directory_path() /
                              ("modex_rotate_predict_" + std::to_string(::getpid()) + ".modex")).string();
    learner.saveModel(file);
    learn::LearnedInHandModel model = learn::loadLearnedInHandModel(file);
    std::filesystem::remove(file);
    const TurnErrors e = turnErrors(model, test);
    std::printf(
        "state %s (%d values, %zu training / %zu held-out pairs, explored in %.0f s, trained in %.0f s): turn error, "
        "degrees, model vs nothing moves: 1 step %.3f vs %.3f; 7 steps open loop %.2f vs %.2f (%ld windows, R^2 %.2f); "
        "7-step windows turning past 5 deg %.2f vs %.2f (%ld); validation loss %.4f, train %.4f\n",
        rotationObjectStateName(st).c_str(), data.state_dim, data.size(), test.size(), explore_s, rep.seconds,
        e.model_1, e.still_1, e.model_7, e.still_7, e.windows, e.r2_7, e.model_7_moving, e.still_7_moving, e.moving, rep.validation_loss,
        rep.train_loss);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace modex::cli
