// `modex explore`, `modex train`, `modex model`, `modex bag`, `modex bench train`.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "cli_args.h"
#include "study_cells.h"
#include "python_reference.h"
#include "modex/core/threads.h"
#include "modex/plan/parallel.h"
#include "modex/core/explore.h"
#include "modex/learn/inhand_model.h"
#include "modex/learn/trainer.h"
#include "modex/ros/transition_bag.h"

namespace fs = std::filesystem;

namespace modex::cli {

namespace {

std::vector<int> intList(const std::string& s, const std::string& option) {
  std::vector<int> out;
  for (const auto& item : splitList(s)) {
    try {
      out.push_back(std::stoi(item));
    } catch (const std::exception&) {
      throw Error("option --" + option + " expects comma-separated integers, got '" + s + "'");
    }
  }
  return out;
}

std::string required(const Args& args, const std::string& key) {
  const std::string v = args.get(key, "");
  if (v.empty()) throw Error("option --" + key + " is required");
  return v;
}

void printEpoch(const learn::EpochReport& r, learn::ModelKind kind) {
  std::printf("epoch %d/%d  train_loss=%.6f  val_loss=%.6f  %s=%.3g  lr=%.2e  elapsed=%.0fs  eta=%.0fs%s\n", r.epoch,
              r.epochs, r.train_loss, r.validation_loss, kind == learn::ModelKind::kForward ? "val_mse_m2" : "val_mae",
              r.validation_mse_m2, r.learning_rate, r.elapsed_s, r.eta_s, r.improved ? "  *" : "");
  std::fflush(stdout);
}

}  // namespace

// Training options shared by `modex train` and the benches: every hyperparameter has a flag.
learn::TrainConfig trainConfigFrom(const Args& args, Setting setting) {
  learn::TrainConfig c = learn::defaultTrainConfig(learn::parseModelKind(args.get("kind", "forward")), setting);
  if (args.options.count("hidden")) c.hidden = intList(args.get("hidden", ""), "hidden");
  c.epochs = static_cast<int>(args.number("epochs", c.epochs));
  c.batch_size = static_cast<int>(args.number("batch", 64));
  c.learning_rate = args.number("lr", 1e-4);
  c.horizon = static_cast<int>(args.number("horizon", 0));
  c.discount = args.number("discount", 0.95);
  c.validation_fraction = args.number("validation", 0.1);
  c.early_stop_patience = static_cast<int>(args.number("patience", 10));
  c.seed = static_cast<std::uint64_t>(args.number("seed", 0));
  c.threads = checkedThreadCount(args.number("threads", 1), "--threads");
  c.resume = args.flag("resume", true);
  c.validate();
  return c;
}

int explore(const Args& args) {
  const HandDescription hand = loadHand(required(args, "hand"));
  ExploreConfig c;
  c.setting = parseSetting(args.get("setting", "sequential"));
  c.transitions = static_cast<int>(args.number("transitions", 10000));
  c.episode_length = static_cast<int>(args.number("episode-length", 50));
  c.seed = static_cast<std::uint64_t>(args.number("seed", 0));
  c.threads = checkedThreadCount(args.number("threads", 2), "--threads");
  const std::string out = required(args, "out");
  const auto t0 = std::chrono::steady_clock::now();
  size_t last = 0;
  const TransitionSet data = modex::explore(SimModel::load(hand), c, [&](size_t done, size_t total) {
    if (done - last >= total / 10 || done == total) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::printf("explore %zu/%zu transitions  %.1fs  eta %.0fs\n", done, total, s, s / done * (total - done));
      std::fflush(stdout);
      last = done;
    }
  });
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ros_bridge::writeTransitionBag(out, data);
  std::printf("explore hand=%s setting=%s transitions=%zu episodes=%d threads=%d seconds=%.1f out=%s\n",
              hand.name.c_str(), settingName(c.setting).c_str(), data.size(),
              (c.transitions + c.episode_length - 1) / c.episode_length, c.threads, seconds, out.c_str());
  return 0;
}

int train(const Args& args) {
  const auto bags = splitList(required(args, "bags"));
  const std::string out = required(args, "out");
  std::vector<ros_bridge::BagReadReport> reports;
  const TransitionSet data = ros_bridge::readTransitionBags(bags, args.flag("recover", false), &reports);
  for (size_t i = 0; i < bags.size(); ++i) {
    std::printf("data %s: %zu transitions%s%s\n", bags[i].c_str(), reports[i].transitions,
                reports[i].recovered ? " -- " : "", reports[i].note.c_str());
  }
  learn::TrainConfig cfg = trainConfigFrom(args, data.setting);
  // a training on its own: every core (the batch split across them, the same statistics)
  if (!args.options.count("threads")) cfg.threads = plan::hardwareThreads();
  cfg.checkpoint_path = args.get("checkpoint", out + ".checkpoint");
  std::printf("train %s model: hand=%s setting=%s transitions=%zu hidden=%s epochs=%d\n",
              learn::modelKindName(cfg.kind).c_str(), data.hand.c_str(), settingName(data.setting).c_str(),
              data.size(), nlohmann::json(cfg.hidden).dump().c_str(), cfg.epochs);
  const learn::TrainResult r =
      learn::train(data, cfg, {{"bags", bags}}, [&](const learn::EpochReport& e) {
        printEpoch(e, cfg.kind);
        return true;
      });
  if (r.resumed_from_epoch > 0) std::printf("(resumed from the checkpoint after epoch %d)\n", r.resumed_from_epoch);
  learn::ModelInfo info = r.info;
  learn::Mlp net = r.net;
  learn::saveModel(out, info, net);
  std::remove(cfg.checkpoint_path.c_str());
  std::printf("wrote %s  %s\n", out.c_str(), info.training.dump().c_str());
  return 0;
}

int model(const Args& args) {
  if (args.words.size() < 3 || args.words[1] != "info") throw Error("usage: modex model info <file>");
  const std::string& path = args.words[2];
  nlohmann::json header;
  std::string blob;
  learn::readContainer(path, &header, &blob);  // which kind of file, before loading it as that kind
  nlohmann::json info;
  if (header.value("type", "") == "inhand_model") {
    info = learn::loadLearnedInHandModel(path).info.toJson();
    info["type"] = "inhand_model";
  } else {
    info = learn::loadModel(path).info().toJson();  // refuses any other kind, naming it
  }
  for (const char* bulky : {"state_mean", "state_std"}) {  // per-dimension normalisers: not what a reader wants
    if (info.contains(bulky)) info.erase(bulky);
  }
  std::printf("%s\n", info.dump(2).c_str());
  return 0;
}

int bag(const Args& args) {
  if (args.words.size() < 3 || (args.words[1] != "info" && args.words[1] != "recover")) {
    throw Error("usage: modex bag info <bag> | modex bag recover <bag> <out.bag>");
  }
  if (args.words[1] == "info") {
    const TransitionSet d = ros_bridge::readTransitionBags({args.words[2]});
    std::printf("bag %s: hand=%s setting=%s transitions=%zu state_dim=%d action_dim=%d\n", args.words[2].c_str(),
                d.hand.c_str(), settingName(d.setting).c_str(), d.size(), d.state_dim, d.action_dim);
    return 0;
  }
  if (args.words.size() < 4) throw Error("usage: modex bag recover <bag> <out.bag>");
  ros_bridge::BagReadReport report;
  const TransitionSet d = ros_bridge::scanTransitionBag(args.words[2], &report);
  ros_bridge::writeTransitionBag(args.words[3], d);
  std::printf("%s: %s -> %s\n", args.words[2].c_str(), report.note.c_str(), args.words[3].c_str());
  return 0;
}

// Training throughput for a hand's model, and its held-out error.
int benchTrain(const Args& args) {
  const HandDescription hand = loadHand(args.get("hand", "myohand"));
  ExploreConfig e;
  e.setting = parseSetting(args.get("setting", "sequential"));
  e.transitions = static_cast<int>(args.number("transitions", 20000));
  e.seed = 1;
  const TransitionSet data = modex::explore(SimModel::load(hand), e);
  learn::TrainConfig cfg = trainConfigFrom(args, e.setting);
  cfg.epochs = static_cast<int>(args.number("epochs", 3));
  double samples = 0, seconds = 0;
  const learn::TrainResult r = learn::train(data, cfg, {}, [&](const learn::EpochReport& rep) {
    samples += rep.samples;
    seconds = rep.elapsed_s;
    return true;
  });
  std::printf("bench train hand=%s setting=%s kind=%s hidden=%s horizon=%d threads=%d transitions=%zu epochs=%d "
              "windows_per_s=%.0f steps_per_s=%.0f val_mse_m2=%.3g\n",
              hand.name.c_str(), settingName(e.setting).c_str(), learn::modelKindName(cfg.kind).c_str(),
              nlohmann::json(cfg.hidden).dump().c_str(), cfg.effectiveHorizon(e.setting), cfg.threads, data.size(),
              r.epochs_run, samples / seconds, samples * cfg.effectiveHorizon(e.setting) / seconds,
              r.info.training.value("validation_mse_m2", 0.0));
  if (args.flag("compare-python", false) && cfg.kind == learn::ModelKind::kForward) {
    std::string widths;
    for (int h : cfg.hidden) widths += (widths.empty() ? "" : ",") + std::to_string(h);
    const double py = pythonReference("train",
                                      {{"state", std::to_string(hand.state_dim)},
                                       {"action", std::to_string(hand.action_dim)},
                                       {"hidden", widths},
                                       {"horizon", std::to_string(cfg.effectiveHorizon(e.setting))},
                                       {"batch", std::to_string(cfg.batch_size)}},
                                      cfg.threads, "windows_per_s");
    std::printf("bench train python_threads=%d python_windows_per_s=%.0f cpp_over_python=%.2f\n", cfg.threads, py,
                samples / seconds / py);
  }
  return 0;
}

// The paper's Fig. 4(a): held-out forward-model error against the amount of
// exploration data, per hand. Eval data: a separate exploration, a tenth the
// size of the largest training set (10:1), from another seed.
int ablationData(const Args& args) {
  std::vector<std::string> hands = splitList(args.get("hands", "robotiq,allegro,shadow,myohand"));
  std::vector<int> sizes = intList(args.get("sizes", "1000,3000,10000,30000"), "sizes");
  const Setting setting = parseSetting(args.get("setting", "sequential"));
  const std::string out = required(args, "out");
  for (const auto& h : hands) loadHand(h);  // bad input fails before any work
  // cells: one (hand, data size) each, written to <out>.cells/, merged into <out>
  std::vector<std::string> ids;
  for (const auto& h : hands)
    for (int n : sizes) ids.push_back(h + ":" + std::to_string(n));
  if (listCells(args, ids)) return 0;
  const fs::path cells = out + ".cells";
  const char* header = "hand,setting,action_dim,train_transitions,epochs_run,eval_transitions,eval_mse_m2,eval_rmse_mm\n";
  const auto merge = [&] { mergeCellFiles(out, cells, ids, header); };
  if (mergeOnly(args)) {
    merge();
    return 0;
  }
  const auto selected = selectedCell(args, ids);
  fs::create_directories(cells);
  const int max_size = *std::max_element(sizes.begin(), sizes.end());
  for (const auto& id : ids) {
    if (selected && id != *selected) continue;
    const std::string name = id.substr(0, id.find(':'));
    const int n = std::stoi(id.substr(id.find(':') + 1));
    const auto model = SimModel::load(loadHand(name));
    ExploreConfig e;
    e.setting = setting;
    e.seed = 1000;
    e.transitions = std::max(500, max_size / 10);
    const TransitionSet eval = modex::explore(model, e);
    e.seed = 1;
    e.transitions = n;
    const TransitionSet data = modex::explore(model, e);
    learn::TrainConfig cfg = trainConfigFrom(args, setting);
    cfg.epochs = static_cast<int>(args.number("epochs", 30));
    const learn::TrainResult r = learn::train(data, cfg);
    learn::InternalModel m(r.info, r.net);
    const learn::Evaluation ev = learn::evaluate(m, eval);
    char row[256];
    std::snprintf(row, sizeof(row), "%s,%s,%d,%d,%d,%zu,%.6g,%.4f\n", name.c_str(), settingName(setting).c_str(),
                  model->description().action_dim, n, r.epochs_run, eval.size(), ev.mse_m2,
                  1000.0 * std::sqrt(ev.mse_m2));
    writeFileAtomically(cells / cellFileName(id), std::string(header) + row);
    std::printf("ablation hand=%s transitions=%d epochs=%d eval_mse_m2=%.3g rmse_mm=%.2f\n", name.c_str(), n,
                r.epochs_run, ev.mse_m2, 1000.0 * std::sqrt(ev.mse_m2));
    std::fflush(stdout);
  }
  merge();
  return 0;
}

}  // namespace modex::cli
