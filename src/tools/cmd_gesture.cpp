// `modex gesture`: realise library gestures (or one generated from text by an
// LLM) on a simulated hand with the quasi-static internal model, and check them.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "cli_args.h"
#include "modex/core/explore.h"
#include "modex/gesture/gesture_planner.h"
#include "modex/gesture/llm_client.h"
#include "modex/learn/trainer.h"
#include "modex/plan/parallel.h"

namespace modex::cli {

learn::TrainConfig trainConfigFrom(const Args& args, Setting setting);

namespace {

std::shared_ptr<learn::InternalModel> loadOrTrain(const Args& args, const std::string& file_option,
                                                  learn::ModelKind kind, const TransitionSet* data) {
  if (args.options.count(file_option)) return std::make_shared<learn::InternalModel>(learn::loadModel(args.get(file_option, "")));
  Args a = args;
  a.options["kind"] = learn::modelKindName(kind);
  learn::TrainConfig cfg = trainConfigFrom(a, Setting::kQuasiStatic);
  if (!args.options.count("lr")) cfg.learning_rate = 1e-3;
  if (!args.options.count("epochs")) cfg.epochs = 100;
  const learn::TrainResult r = learn::train(*data, cfg);
  std::printf("trained %s model: %d epochs, validation %.3g\n", learn::modelKindName(kind).c_str(), r.epochs_run,
              r.history.back().validation_mse_m2);
  return std::make_shared<learn::InternalModel>(r.info, r.net);
}

gesture::LlmConfig llmConfigFrom(const Args& args) {
  gesture::LlmConfig c;
  c.url = args.get("llm-url", c.url);
  c.model = args.get("llm-model", c.model);
  c.api_key_env = args.get("llm-key-env", c.api_key_env);
  c.timeout_s = args.number("llm-timeout", c.timeout_s);
  c.retries = static_cast<int>(args.number("llm-retries", c.retries));
  return c;
}

}  // namespace

int gestureCommand(const Args& args) {
  const HandDescription hand = loadHand(args.get("hand", "allegro"));
  const gesture::GestureConventions conventions = gesture::loadConventions(hand);
  const std::string library_path = args.get("library", gesture::GestureLibrary::defaultPath(hand.name));
  gesture::GestureLibrary library = gesture::GestureLibrary::load(library_path, hand.name);

  if (args.words.size() >= 2 && args.words[1] == "prompt") {
    const gesture::Prompt p = gesture::buildPrompt(conventions, library.exemplars(), args.get("request", "scissors"));
    std::printf("--- system\n%s--- user\n%s\n", p.system.c_str(), p.user.c_str());
    return 0;
  }

  // the gestures to try: generated from --text, or from the library
  std::vector<gesture::LibraryGesture> gestures;  // to realise
  if (args.options.count("text")) {
    const gesture::LlmClient client(llmConfigFrom(args));
    const gesture::GeneratedCost g = gesture::generateCostFunction(client, conventions, library, args.get("text", ""));
    std::printf("LLM wrote %s:\n%s\n", g.checked.function_name.c_str(), g.source.c_str());
    gesture::LibraryGesture lg;
    lg.name = gesture::checkedGestureName(args.get("save", "generated"));
    lg.description = g.request;
    lg.origin = "llm " + client.config().model;
    lg.source = g.source;
    if (const auto* known = library.find(args.get("check-as", ""))) lg.check = known->check;
    gestures.push_back(lg);
  } else {
    const std::string names = args.get("names", "all");
    if (names == "all") gestures = library.gestures();
    for (const auto& n : names == "all" ? std::vector<std::string>{} : splitList(names)) {
      const auto* g = library.find(n);
      if (!g) throw Error("the library " + library_path + " has no gesture '" + n + "'");
      gestures.push_back(*g);
    }
  }

  const int threads = plan::checkedThreads(args.number("threads", plan::hardwareThreads()), "--threads");
  const auto sim = SimModel::load(hand);
  TransitionSet data;
  if (!args.options.count("forward")) {
    ExploreConfig e;
    e.setting = Setting::kQuasiStatic;
    e.transitions = static_cast<int>(args.number("transitions", 5000));
    e.seed = 1;
    data = explore(sim, e);
    std::printf("explored %zu quasi-static transitions on %s\n", data.size(), hand.name.c_str());
  }
  plan::ModelSet models;
  models.forward = loadOrTrain(args, "forward", learn::ModelKind::kForward, &data);
  if (args.flag("bidirectional", true)) {
    models.inverse = loadOrTrain(args, "inverse", learn::ModelKind::kInverse, &data);
  }
  gesture::GestureConfig cfg = gesture::GestureConfig::defaults(hand.name);
  cfg.mpc_steps = static_cast<int>(args.number("steps", cfg.mpc_steps));
  cfg.correct_offset = args.flag("correct-offset", true);
  cfg.return_to_best = args.flag("return-to-best", true);
  cfg.planner.iterations = static_cast<int>(args.number("iterations", cfg.planner.iterations));
  cfg.planner.samples = static_cast<int>(args.number("samples", cfg.planner.samples));
  cfg.planner.threads = threads;
  plan::pinMathThreads(1);  // the planner's threads each run one GEMM stream
  gesture::GesturePlanner planner(hand, models, cfg);

  // an LLM's function (or one saved from it) compiles and runs only in the sandbox
  std::unique_ptr<gesture::CostSandbox> sandbox;
  for (const auto& g : gestures) {
    if (!g.trusted() && !sandbox) sandbox = std::make_unique<gesture::CostSandbox>();
  }
  int passed = 0, checked = 0;
  // --save-poses FILE: each gesture's final pose, for scripts/render_gestures.sh
  nlohmann::json poses = {{"hand", hand.name}, {"gestures", nlohmann::json::array()}};
  for (const auto& g : gestures) {
    const gesture::GestureTrial t = gesture::tryGestureInSim(sim, planner, conventions, g, 1, sandbox.get());
    poses["gestures"].push_back({{"name", g.name}, {"passed", t.passed}, {"checked", g.check.has_value()},
                                 {"qpos", t.final_qpos}});
    std::printf("gesture hand=%s name=%s evaluated_in=%s passed=%s predicted_cost=%.4f final_cost=%.4f steps=%d%s ms_per_step=%.1f\n",
                hand.name.c_str(), g.name.c_str(), g.trusted() ? "in-process" : "sandbox", g.check ? (t.passed ? "1" : "0") : "- (no check)",
                t.result.predicted_cost, t.result.final_cost, t.result.steps,
                t.result.returned_to_best ? " (the last returned to the best)" : "", t.result.step_ms.back());
    if (g.check) {
      ++checked;
      passed += t.passed;
      std::printf("  check: %s\n", t.check.report.c_str());
    }
    std::fflush(stdout);
    if (args.options.count("text") && args.options.count("save")) {
      library.add(g, args.flag("replace", false));
      library.save(library_path);
      std::printf("saved '%s' into %s\n", g.name.c_str(), library_path.c_str());
    }
  }
  if (args.options.count("save-poses")) {
    std::ofstream(args.get("save-poses", "")) << poses.dump(1) << "\n";
    std::printf("wrote the gestures' poses to %s\n", args.get("save-poses", "").c_str());
  }
  if (checked) std::printf("gestures passed %d of %d on %s\n", passed, checked, hand.name.c_str());
  return checked == 0 || passed == checked ? 0 : 1;
}

}  // namespace modex::cli
