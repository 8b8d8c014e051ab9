// `modex eval reach`: the paper's Table 1 study, in-process and resumable.
// Each (hand, setting) group runs in its own process (both cores: --jobs 2);
// a group trains its models once (kept in <out>/models, reused on resume),
// then evaluates every method, appending one row per finished cell to
// <out>/cells/<hand>_<setting>.csv. A cell already there is not redone.
// At the end the cells are merged into <out>/reach.csv and <out>/reach.md.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "child_runs.h"
#include "cli_args.h"
#include "model_free_cell.h"
#include "study_cells.h"
#include "modex/core/explore.h"
#include "modex/learn/trainer.h"
#include "modex/plan/parallel.h"
#include "modex/plan/reach_eval.h"

namespace fs = std::filesystem;

namespace modex::cli {

learn::TrainConfig trainConfigFrom(const Args& args, Setting setting);

namespace {
// The planner's threads in each child: by default the cores shared among the --jobs
// children, so that they do not oversubscribe the machine.
int plannerThreads(const Args& args) {
  const int jobs = static_cast<int>(args.number("jobs", 2));
  return plan::checkedThreads(args.number("threads", std::max(1, plan::hardwareThreads() / std::max(1, jobs))),
                              "--threads");
}

// A cell's data: config/study/reach.yaml (the authors' volumes where known), or its `quick`
// entry with --quick true; the command-line flags override either.
struct StudyVolume {
  int transitions = 0;
  int epochs = 0;
  std::string source;  // whose figures these are, for reach.md
};

StudyVolume studyVolume(const Args& args, const std::string& hand, Setting setting) {
  const std::string path = defaultPackageRoot() + "/config/study/reach.yaml";
  const std::string s = settingName(setting);
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw Error(path + ": " + e.what());
  }
  const bool quick = args.flag("quick", false);
  YAML::Node entry = root["quick"][s];
  StudyVolume v;
  v.source = "the project's (quick)";
  if (!quick && root["cells"] && root["cells"][hand] && root["cells"][hand][s]) {
    entry = root["cells"][hand][s];
    v.source = entry["source"] ? entry["source"].as<std::string>() : "config/study/reach.yaml";
  }
  if (!entry || !entry["transitions"] || !entry["epochs"]) {
    throw Error(path + ": no transitions and epochs for " + hand + " " + s + " (nor under quick)");
  }
  const bool qs = setting == Setting::kQuasiStatic;
  v.transitions = static_cast<int>(args.number(qs ? "transitions-qs" : "transitions-seq", entry["transitions"].as<int>()));
  v.epochs = static_cast<int>(args.number(qs ? "epochs-qs" : "epochs-seq", entry["epochs"].as<int>()));
  if (args.options.count(qs ? "transitions-qs" : "transitions-seq") || args.options.count(qs ? "epochs-qs" : "epochs-seq")) {
    v.source = "the command line's";
  }
  if (v.transitions <= 0 || v.epochs <= 0) {
    throw Error(hand + " " + s + ": transitions and epochs must be > 0, got " + std::to_string(v.transitions) +
                " and " + std::to_string(v.epochs));
  }
  return v;
}

// A model kept from an earlier run is reused only if it says it was trained for this
// group: on this version of the hand's MJCF (checkFor compares the CRC it records; a
// model saved before models recorded it cannot be compared) and on data of this size.
void checkTrainedForCell(const learn::InternalModel& model, std::size_t transitions, const std::string& where) {
  const nlohmann::json& p = model.info().provenance;
  if (!p.is_object() || !p.contains("hand_model_crc32")) {
    throw Error(where + " records no version of the hand model it was trained on: it may be another hand's");
  }
  const long had = p.value("transitions", -1L);
  if (had != static_cast<long>(transitions)) {
    throw Error(where + " was trained on " + std::to_string(had) + " transitions, this group explores " +
                std::to_string(transitions));
  }
}

// The last two columns: success at 0.75x and 0.5x the hand's threshold (kStricter); empty where a
// cell has none (rows written before 2026-12-21, and the model-free cells).
const char* kCsvHeader = "hand,setting,method,success_rate,reach_error_cm,planning_samples,ms_per_step,train_transitions,"
                         "episodes,authors_error_cm,success_rate_0.75x,success_rate_0.5x";
const std::vector<double> kStricter = {0.75, 0.5};

// A cell file written before the header grew gets the current header; its rows stay as they are.
void upgradeHeader(const fs::path& cells) {
  std::ifstream in(cells);
  std::string first, rest, line;
  std::getline(in, first);
  if (first == kCsvHeader) return;
  while (std::getline(in, line)) rest += line + "\n";
  in.close();
  writeFileAtomically(cells, std::string(kCsvHeader) + "\n" + rest);
}

// The paper's Table 1: S.R. %, R.E. cm, P.S.
struct PaperCell {
  double sr, re;
  const char* ps;
};
const std::map<std::string, PaperCell>& paperTable() {
  static const std::map<std::string, PaperCell> t = {
      {"quasi_static/fm_rs/robotiq", {79, 0.80, "10k"}},   {"quasi_static/fm_rs/allegro", {49, 1.47, "10k"}},
      {"quasi_static/fm_rs/shadow", {22, 1.78, "10k"}},    {"quasi_static/fm_rs/myohand", {34, 1.58, "10k"}},
      {"quasi_static/fm_bgd/robotiq", {82, 0.76, "38.4k"}}, {"quasi_static/fm_bgd/allegro", {66, 1.33, "38.4k"}},
      {"quasi_static/fm_bgd/shadow", {45, 1.50, "38.4k"}},  {"quasi_static/fm_bgd/myohand", {66, 1.13, "38.4k"}},
      {"quasi_static/fm_cem/robotiq", {88, 0.77, "1.2k"}},  {"quasi_static/fm_cem/allegro", {70, 1.34, "1.2k"}},
      {"quasi_static/fm_cem/shadow", {55, 1.45, "1.2k"}},   {"quasi_static/fm_cem/myohand", {77, 1.01, "2.0k"}},
      {"quasi_static/modex/robotiq", {91, 0.72, "0.8k"}},   {"quasi_static/modex/allegro", {72, 1.32, "1.0k"}},
      {"quasi_static/modex/shadow", {54, 1.47, "1.0k"}},    {"quasi_static/modex/myohand", {87, 0.87, "2.0k"}},
      {"sequential/fm_rs/robotiq", {84, 0.76, "50k"}},      {"sequential/fm_rs/allegro", {53, 1.50, "50k"}},
      {"sequential/fm_rs/shadow", {45, 1.60, "50k"}},       {"sequential/fm_rs/myohand", {7, 2.50, "50k"}},
      {"sequential/fm_bgd/robotiq", {80, 0.83, "38.4k"}},   {"sequential/fm_bgd/allegro", {62, 1.38, "38.4k"}},
      {"sequential/fm_bgd/shadow", {43, 1.56, "38.4k"}},    {"sequential/fm_bgd/myohand", {85, 1.20, "38.4k"}},
      {"sequential/fm_cem/robotiq", {90, 0.74, "2.0k"}},    {"sequential/fm_cem/allegro", {86, 1.19, "2.0k"}},
      {"sequential/fm_cem/shadow", {50, 1.52, "2.4k"}},     {"sequential/fm_cem/myohand", {77, 1.25, "2.4k"}},
      {"sequential/modex/robotiq", {96, 0.51, "1.2k"}},     {"sequential/modex/allegro", {89, 1.16, "1.2k"}},
      {"sequential/modex/shadow", {56, 1.48, "1.2k"}},      {"sequential/modex/myohand", {88, 1.18, "1.8k"}},
      {"sequential/sac/robotiq", {89, 0.74, "-"}},          {"sequential/sac/allegro", {50, 1.52, "-"}},
      {"sequential/sac/shadow", {38, 1.65, "-"}},           {"sequential/sac/myohand", {62, 1.52, "-"}},
      {"sequential/sar/robotiq", {8, 2.03, "-"}},           {"sequential/sar/allegro", {0, 2.44, "-"}},
      {"sequential/sar/shadow", {2, 2.38, "-"}},            {"sequential/sar/myohand", {0, 2.54, "-"}},
  };
  return t;
}

std::set<std::string> doneMethods(const std::string& csv) {
  std::set<std::string> done;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    const auto f = splitList(line);
    if (f.size() >= 3) done.insert(f[2]);
  }
  return done;
}

// A group's data: the exploration its models train on (seed 1) and the held-out states its
// targets are drawn from (seed 2).
struct GroupData {
  TransitionSet data, held_out;
};

GroupData exploreGroup(std::shared_ptr<const SimModel> sim, Setting setting, int transitions) {
  ExploreConfig e;
  e.setting = setting;
  e.transitions = transitions;
  e.seed = 1;
  e.threads = 1;
  GroupData g;
  g.data = explore(sim, e);
  e.seed = 2;
  e.transitions = std::max(1000, transitions / 10);
  g.held_out = explore(sim, e);
  return g;
}

// The group's forward and inverse models: kept in <out>/models if they were trained for this
// group, else trained (resumably) and kept.
plan::ModelSet groupModels(const Args& args, const HandDescription& hand, std::shared_ptr<const SimModel> sim,
                           Setting setting, const TransitionSet& data, const StudyVolume& volume, const fs::path& out,
                           const std::string& tag) {
  plan::ModelSet models;
  models.simulator = sim;
  for (auto kind : {learn::ModelKind::kForward, learn::ModelKind::kInverse}) {
    const fs::path path = out / "models" / (tag + "_" + learn::modelKindName(kind) + ".modex");
    std::shared_ptr<learn::InternalModel> model;
    if (fs::exists(path)) {
      try {
        model = std::make_shared<learn::InternalModel>(learn::loadModel(path.string()));
        model->checkFor(hand, kind, path.string());
        checkTrainedForCell(*model, data.size(), path.string());
        std::printf("[%s] reusing %s\n", tag.c_str(), path.c_str());
      } catch (const Error& e) {
        std::printf("[%s] not reusing a model: %s\n", tag.c_str(), e.what());
        model.reset();
      }
    }
    if (!model) {
      Args a = args;
      a.options["kind"] = learn::modelKindName(kind);
      learn::TrainConfig cfg = trainConfigFrom(a, setting);
      cfg.learning_rate = args.number("lr", 1e-3);
      cfg.epochs = volume.epochs;
      cfg.checkpoint_path = path.string() + ".checkpoint";
      const learn::TrainResult r =
          learn::train(data, cfg, {{"explore_seed", 1}, {"transitions", static_cast<long>(data.size())}},
                       [&](const learn::EpochReport& rep) {
                         if (rep.epoch % 10 == 0 || rep.epoch == rep.epochs) {
                           std::printf("[%s] %s epoch %d/%d val %.4g eta %.0fs\n", tag.c_str(),
                                       learn::modelKindName(kind).c_str(), rep.epoch, rep.epochs,
                                       rep.validation_mse_m2, rep.eta_s);
                           std::fflush(stdout);
                         }
                         return true;
                       });
      learn::ModelInfo info = r.info;
      learn::Mlp net = r.net;
      learn::saveModel(path.string(), info, net);
      fs::remove(cfg.checkpoint_path);
      model = std::make_shared<learn::InternalModel>(info, net);
    }
    (kind == learn::ModelKind::kForward ? models.forward : models.inverse) = model;
  }
  return models;
}

// How the study evaluates a model-based method in a cell (the check reruns it the same way).
plan::ReachEvalConfig cellEvalConfig(const Args& args, plan::Method method, Setting setting, int episodes) {
  const bool qs = setting == Setting::kQuasiStatic;
  plan::ReachEvalConfig eval;
  // the slow cells (MuJoCo as the model; 50k-sample shooting; BGD's 100 gradient steps) get fewer episodes
  const bool slow = method == plan::Method::kSimCem ||
                    (!qs && (method == plan::Method::kFmRs || method == plan::Method::kFmBgd));
  eval.episodes = slow ? std::min(episodes, static_cast<int>(args.number("slow-episodes", 20))) : episodes;
  eval.max_steps = qs ? 1 : static_cast<int>(args.number("max-steps-seq", 30));
  eval.seed = 0;
  eval.stricter = kStricter;
  return eval;
}

// One (hand, setting) group: models, then every method not yet in its cell file.
int runGroup(const Args& args, const std::string& hand_name, Setting setting, const fs::path& out) {
  const HandDescription hand = loadHand(hand_name);
  const auto sim = SimModel::load(hand);
  const std::string tag = hand_name + "_" + settingName(setting);
  const fs::path cells = out / "cells" / (tag + ".csv");
  const auto methods = splitList(args.get("methods", "fm_rs,fm_bgd,fm_cem,modex,sim_cem"));
  const auto done = doneMethods(cells.string());
  std::vector<std::string> pending;
  for (const auto& m : methods) {
    if (!done.count(m)) pending.push_back(m);
  }
  if (pending.empty()) {
    std::printf("[%s] all cells done\n", tag.c_str());
    return 0;
  }
  const bool qs = setting == Setting::kQuasiStatic;
  const StudyVolume volume = studyVolume(args, hand_name, setting);
  std::printf("[%s] data: %d transitions, %d epochs (%s)\n", tag.c_str(), volume.transitions, volume.epochs,
              volume.source.c_str());
  std::fflush(stdout);
  const GroupData group = exploreGroup(sim, setting, volume.transitions);
  const TransitionSet& data = group.data;
  const TransitionSet& held_out = group.held_out;

  bool model_based = false;
  for (const auto& m : pending) model_based = model_based || !isModelFreeMethod(m);
  plan::ModelSet models;
  models.simulator = sim;
  // SAC and SAR need no forward or inverse model
  if (model_based) models = groupModels(args, hand, sim, setting, data, volume, out, tag);

  const int episodes = static_cast<int>(args.number("episodes", 100));
  const auto targets = plan::drawTargets(held_out, episodes, 3);
  const bool fresh = !fs::exists(cells);
  if (!fresh) upgradeHeader(cells);
  std::ofstream csv(cells, std::ios::app);
  if (fresh) csv << kCsvHeader << "\n";
  for (const auto& name : pending) {
    if (isModelFreeMethod(name)) {
      if (qs) {  // as the paper: model-free methods do not succeed in one step
        std::printf("[%s] %s: no quasi-static cell for model-free methods (the paper excludes them)\n", tag.c_str(),
                    name.c_str());
        continue;
      }
      const ModelFreeCellResult r = runModelFreeCell(args, hand, sim, setting, data, targets, name, out);
      char row[512];
      std::snprintf(row, sizeof(row), "%s,%s,%s,%.1f,%.3f,%d,%.2f,%ld,%d,%.3f,,", hand_name.c_str(),
                    settingName(setting).c_str(), name.c_str(), r.summary.success_rate, r.summary.reach_error_cm, 0,
                    r.summary.ms_per_step, r.train_transitions, r.summary.episodes, r.summary.authors_error_cm);
      csv << row << "\n";
      csv.flush();
      std::printf("[%s] cell %s\n", tag.c_str(), row);
      std::fflush(stdout);
      continue;
    }
    const plan::Method method = plan::parseMethod(name);
    const plan::ReachEvalConfig eval = cellEvalConfig(args, method, setting, episodes);
    const auto t0 = std::chrono::steady_clock::now();
    plan::PlannerConfig cfg = plan::PlannerConfig::defaults(setting, hand_name);
    cfg.threads = plannerThreads(args);
    const plan::ReachSummary s = plan::evaluateReach(
        hand, setting, method, cfg, models, targets, eval,
        [&](int d, int n) {
          if (d % std::max(1, n / 5) == 0) {
            const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            std::printf("[%s %s] episode %d/%d  %.0fs  eta %.0fs\n", tag.c_str(), name.c_str(), d, n, el,
                        el / d * (n - d));
            std::fflush(stdout);
          }
        });
    char row[512];
    std::snprintf(row, sizeof(row), "%s,%s,%s,%.1f,%.3f,%ld,%.2f,%zu,%d,%.3f,%.1f,%.1f", hand_name.c_str(),
                  settingName(setting).c_str(), name.c_str(), s.success_rate, s.reach_error_cm, s.planning_samples,
                  s.ms_per_step, data.size(), s.episodes, s.authors_error_cm, s.success_rate_stricter[0],
                  s.success_rate_stricter[1]);
    csv << row << "\n";
    csv.flush();
    std::printf("[%s] cell %s\n", tag.c_str(), row);
    std::fflush(stdout);
  }
  return 0;
}

void writeReport(const fs::path& out) {
  std::vector<std::vector<std::string>> rows;
  for (const auto& f : fs::directory_iterator(out / "cells")) {
    std::ifstream in(f.path());
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) rows.push_back(splitList(line));
  }
  const std::vector<std::string> hands = {"robotiq", "allegro", "shadow", "myohand"},
                                 methods = {"sac", "sar", "fm_rs", "fm_bgd", "fm_cem", "modex", "sim_cem"};
  const std::map<std::string, std::string> label = {{"fm_rs", "FM+RS"}, {"fm_bgd", "FM+BGD"}, {"fm_cem", "FM+CEM"},
                                                    {"modex", "MoDex"}, {"sim_cem", "SIM+CEM"}, {"sac", "SAC"},
                                                    {"sar", "SAR"}};
  auto find = [&](const std::string& h, const std::string& s, const std::string& m) -> const std::vector<std::string>* {
    for (const auto& r : rows) {
      if (r.size() >= 10 && r[0] == h && r[1] == s && r[2] == m) return &r;
    }
    return nullptr;
  };
  std::ostringstream csv;
  csv << kCsvHeader << "\n";
  for (const auto& s : {"quasi_static", "sequential"}) {
    for (const auto& h : hands) {
      for (const auto& m : methods) {
        if (const auto* r = find(h, s, m)) {
          for (size_t i = 0; i < r->size(); ++i) csv << (i ? "," : "") << (*r)[i];
          csv << "\n";
        }
      }
    }
  }
  writeFileAtomically(out / "reach.csv", csv.str());
  std::ostringstream md;
  md << "# Fingertip reach (the paper's Table 1): ours against the paper\n\n"
     << "Each cell: S.R. (%) / R.E. (cm) / P.S. (samples per planning step). R.E. here is the mean over\n"
     << "fingertips of the fingertip-target distance at the end of the episode (the authors' code divides the\n"
     << "norm of the concatenated error by 5: that figure is in reach.csv as authors_error_cm). Paper figures\n"
     << "in brackets. Generated by `modex eval reach`; ms/step is the median planning time per MPC step.\n\n";
  for (const auto& s : {"quasi_static", "sequential"}) {
    md << "## " << (std::string(s) == "quasi_static" ? "Quasi-static" : "Sequential") << "\n\n| method |";
    for (const auto& h : hands) md << " " << h << " |";
    md << "\n|---|";
    for (size_t i = 0; i < hands.size(); ++i) md << "---|";
    md << "\n";
    for (const auto& m : methods) {
      const bool model_free = isModelFreeMethod(m);
      if (model_free && std::string(s) == "quasi_static") continue;  // the paper excludes them there
      md << "| " << label.at(m) << " |";
      for (const auto& h : hands) {
        const auto* r = find(h, s, m);
        const auto p = paperTable().find(std::string(s) + "/" + m + "/" + h);
        char cell[256];
        if (r) {
          if (model_free) {  // no planning samples: the transitions it trained on instead
            std::snprintf(cell, sizeof(cell), " %s / %s / - (%s transitions)", (*r)[3].c_str(), (*r)[4].c_str(),
                          (*r)[7].c_str());
          } else {
            std::snprintf(cell, sizeof(cell), " %s / %s / %s", (*r)[3].c_str(), (*r)[4].c_str(), (*r)[5].c_str());
          }
        } else {
          std::snprintf(cell, sizeof(cell), " -");
        }
        md << cell;
        if (p != paperTable().end()) {
          std::snprintf(cell, sizeof(cell), " (%g / %.2f / %s)", p->second.sr, p->second.re, p->second.ps);
          md << cell;
        }
        if (r) md << " " << (*r)[6] << " ms";
        md << " |";
      }
      md << "\n";
    }
    // which data the model-based rows trained on (config/study/reach.yaml: the authors' where known)
    md << "\nModels trained on (random-exploration transitions):";
    for (const auto& h : hands) {
      for (const auto& m : methods) {
        const auto* r = find(h, s, m);
        if (r && !isModelFreeMethod(m)) {
          md << " " << h << " " << (*r)[7] << ";";
          break;
        }
      }
    }
    md << "\n\n";
    // the stricter thresholds separate the methods where the hand's own saturates
    bool strict = false;
    for (const auto& m : methods) {
      for (const auto& h : hands) {
        const auto* r = find(h, s, m);
        strict = strict || (r && r->size() >= 12);
      }
    }
    if (strict) {
      md << "Success (%) at 0.75x / 0.5x the hand's threshold (same episodes, run on to the stricter one):\n\n"
         << "| method |";
      for (const auto& h : hands) md << " " << h << " |";
      md << "\n|---|";
      for (size_t i = 0; i < hands.size(); ++i) md << "---|";
      md << "\n";
      for (const auto& m : methods) {
        if (isModelFreeMethod(m)) continue;
        md << "| " << label.at(m) << " |";
        for (const auto& h : hands) {
          const auto* r = find(h, s, m);
          md << " " << (r && r->size() >= 12 ? (*r)[10] + " / " + (*r)[11] : std::string("-")) << " |";
        }
        md << "\n";
      }
      md << "\n";
    }
  }
  // the paper's data-consumption claim, per hand: MoDex's data as a share of SAC's, and both successes
  bool any = false;
  for (const auto& h : hands) {
    const auto* modex = find(h, "sequential", "modex");
    const auto* sac = find(h, "sequential", "sac");
    if (!modex || !sac) continue;
    if (!any) {
      md << "## Data: MoDex against SAC (sequential)\n\n| hand | MoDex transitions | SAC transitions | ratio | "
            "MoDex S.R. | SAC S.R. |\n|---|---|---|---|---|---|\n";
      any = true;
    }
    const double ratio = std::stod((*modex)[7]) / std::max(1.0, std::stod((*sac)[7]));
    char line[256];
    std::snprintf(line, sizeof(line), "| %s | %s | %s | %.1f %% | %s | %s |\n", h.c_str(), (*modex)[7].c_str(),
                  (*sac)[7].c_str(), 100 * ratio, (*modex)[3].c_str(), (*sac)[3].c_str());
    md << line;
  }
  if (any) md << "\n";
  writeFileAtomically(out / "reach.md", md.str());
}

// Merges every group's cells into reach.csv and reach.md, one merge at a time.
void mergeReport(const fs::path& out) {
  MergeLock lock(out / "reach.csv");
  writeReport(out);
}

// The 95 % Wilson score interval of a success rate of k in n, in [0, 1].
std::pair<double, double> wilsonInterval(int k, int n) {
  const double z = 1.96, p = static_cast<double>(k) / n, z2 = z * z;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half = z / (1 + z2 / n) * std::sqrt(p * (1 - p) / n + z2 / (4.0 * n * n));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

// `eval reach --check DIR`: reruns the first `--check-episodes` (10) episodes of every
// model-based cell of DIR/reach.csv with the models in DIR/models (trained again, with the
// study's seeds, where they are missing) and says whether the stored success rate lies in the
// rerun's 95 % binomial (Wilson) interval. Writes DIR/reach_check.csv; exits 1 if a cell does not.
int checkStudy(const Args& args, const fs::path& dir) {
  const fs::path csv_path = dir / "reach.csv";
  std::ifstream in(csv_path);
  if (!in) throw Error("--check: no " + csv_path.string() + " (run `modex eval reach --out " + dir.string() + "` first)");
  const int check_episodes = static_cast<int>(args.number("check-episodes", 10));
  if (check_episodes < 1) throw Error("--check-episodes must be >= 1");
  std::string line;
  std::getline(in, line);
  std::map<std::pair<std::string, std::string>, std::vector<std::vector<std::string>>> groups;
  while (std::getline(in, line)) {
    const auto f = splitList(line);
    if (f.size() < 10) throw Error(csv_path.string() + ": a row with " + std::to_string(f.size()) + " fields: " + line);
    groups[{f[0], f[1]}].push_back(f);
  }
  fs::create_directories(dir / "models");
  std::optional<std::set<std::string>> only;  // --methods: check these cells only
  if (args.options.count("methods")) {
    only.emplace();
    for (const auto& m : splitList(args.get("methods", ""))) {
      if (!isModelFreeMethod(m)) plan::parseMethod(m);  // an unknown name is refused, naming the known ones
      only->insert(m);
    }
  }
  std::ostringstream report;
  report << "hand,setting,method,stored_success_rate,stored_episodes,rerun_success_rate,rerun_episodes,"
            "interval_low,interval_high,within\n";
  int checked = 0, outside = 0;
  for (const auto& [key, rows] : groups) {
    const auto& [hand_name, setting_name] = key;
    const HandDescription hand = loadHand(hand_name);
    const Setting setting = parseSetting(setting_name);
    const auto sim = SimModel::load(hand);
    const std::string tag = hand_name + "_" + setting_name;
    std::vector<const std::vector<std::string>*> model_based;
    for (const auto& r : rows) {
      if (only && !only->count(r[2])) continue;
      if (isModelFreeMethod(r[2])) {
        std::printf("[check %s] %s: not rerun (a model-free policy; its curve is in rl_curves/)\n", tag.c_str(),
                    r[2].c_str());
      } else {
        model_based.push_back(&r);
      }
    }
    if (model_based.empty()) continue;
    StudyVolume volume = studyVolume(args, hand_name, setting);
    volume.transitions = std::stoi((*model_based.front())[7]);  // the data the row's models saw
    const GroupData group = exploreGroup(sim, setting, volume.transitions);
    const plan::ModelSet models = groupModels(args, hand, sim, setting, group.data, volume, dir, tag);
    const auto targets = plan::drawTargets(group.held_out, static_cast<int>(args.number("episodes", 100)), 3);
    for (const auto* r : model_based) {
      const plan::Method method = plan::parseMethod((*r)[2]);
      plan::ReachEvalConfig eval = cellEvalConfig(args, method, setting, check_episodes);
      eval.stricter.clear();
      plan::PlannerConfig cfg = plan::PlannerConfig::defaults(setting, hand_name);
      cfg.threads = plannerThreads(args);
      const plan::ReachSummary s = plan::evaluateReach(hand, setting, method, cfg, models, targets, eval);
      const int k = static_cast<int>(std::lround(s.success_rate * s.episodes / 100.0));
      const auto [lo, hi] = wilsonInterval(k, s.episodes);
      const double stored = std::stod((*r)[3]) / 100.0;
      const bool within = stored >= lo - 1e-9 && stored <= hi + 1e-9;
      ++checked;
      outside += !within;
      char row[256];
      std::snprintf(row, sizeof(row), "%s,%s,%s,%s,%s,%.1f,%d,%.1f,%.1f,%s", hand_name.c_str(), setting_name.c_str(),
                    (*r)[2].c_str(), (*r)[3].c_str(), (*r)[8].c_str(), s.success_rate, s.episodes, 100 * lo, 100 * hi,
                    within ? "yes" : "no");
      report << row << "\n";
      std::printf("[check %s] %s: stored %s %% (%s episodes), rerun %.0f %% of %d, 95 %% interval %.0f-%.0f %%: %s\n",
                  tag.c_str(), (*r)[2].c_str(), (*r)[3].c_str(), (*r)[8].c_str(), s.success_rate, s.episodes,
                  100 * lo, 100 * hi, within ? "within" : "OUTSIDE");
      std::fflush(stdout);
    }
  }
  writeFileAtomically(dir / "reach_check.csv", report.str());
  std::printf("check: %d cells rerun, %d outside their interval; wrote %s\n", checked, outside,
              (dir / "reach_check.csv").c_str());
  return outside == 0 ? 0 : 1;
}

}  // namespace

// The paper's Fig. 4(b) and appendix: reach error against the planning budget
// (samples per iteration, CEM iterations) for modex, fm_cem and sim_cem, with
// the models `eval reach` trained (in <out>/models).
int evalAblation(const Args& args) {
  const fs::path out = args.get("out", "docs/results");
  const std::string hand_name = args.get("hand", "myohand");
  const Setting setting = parseSetting(args.get("setting", "quasi_static"));
  const auto methods = splitList(args.get("methods", "modex,fm_cem,sim_cem"));
  for (const auto& m : methods) plan::parseMethod(m);
  const int threads = plan::checkedThreads(args.number("threads", plan::hardwareThreads()), "--threads");
  plan::pinMathThreads(1);  // the planner's threads each run one GEMM stream
  const HandDescription hand = loadHand(hand_name);
  const std::string tag = hand_name + "_" + settingName(setting);
  const bool qs = setting == Setting::kQuasiStatic;
  const int episodes = static_cast<int>(args.number("episodes", 30));

  // cells: one budget point (method, samples per iteration, iterations) each
  const int base_iterations = plan::PlannerConfig::defaults(setting).iterations;
  const int base_samples = plan::PlannerConfig::defaults(setting).samples;
  std::vector<std::string> ids;
  for (const auto& m : methods) {
    for (int n : {50, 100, 200, 400, 800}) ids.push_back(m + ":" + std::to_string(n) + ":" + std::to_string(base_iterations));
    for (int it : {1, 2, 3, 5, 8}) {
      if (it != base_iterations) ids.push_back(m + ":" + std::to_string(base_samples) + ":" + std::to_string(it));
    }
  }
  if (listCells(args, ids)) return 0;
  const fs::path cells = out / "ablation_cells" / tag;
  const fs::path csv_path = out / ("ablation_budget_" + tag + ".csv");
  const char* header = "hand,setting,method,samples,iterations,planning_samples,success_rate,reach_error_cm,episodes\n";
  const auto merge = [&] { mergeCellFiles(csv_path, cells, ids, header); };
  if (mergeOnly(args)) {
    merge();
    std::printf("wrote %s\n", csv_path.c_str());
    return 0;
  }
  const auto selected = selectedCell(args, ids);

  plan::ModelSet models;
  models.simulator = SimModel::load(hand);
  for (auto kind : {learn::ModelKind::kForward, learn::ModelKind::kInverse}) {
    const fs::path path = out / "models" / (tag + "_" + learn::modelKindName(kind) + ".modex");
    if (!fs::exists(path)) throw Error("no model " + path.string() + ": run `modex eval reach` for this hand first");
    auto model = std::make_shared<learn::InternalModel>(learn::loadModel(path.string()));
    model->checkFor(hand, kind, path.string());  // refuses a model of another version of the hand
    (kind == learn::ModelKind::kForward ? models.forward : models.inverse) = model;
  }
  ExploreConfig e;
  e.setting = setting;
  e.seed = 2;
  e.transitions = 1000;
  const auto targets = plan::drawTargets(explore(models.simulator, e), 100, 3);
  fs::create_directories(cells);
  auto run = [&](const std::string& id) {
    std::vector<std::string> f;  // method:samples:iterations
    std::istringstream parts(id);
    for (std::string part; std::getline(parts, part, ':');) f.push_back(part);
    const std::string m = f.at(0);
    const int samples = std::stoi(f.at(1)), iterations = std::stoi(f.at(2));
    plan::PlannerConfig cfg = plan::PlannerConfig::defaults(setting, hand_name);
    cfg.samples = samples;
    cfg.iterations = iterations;
    cfg.elites = std::min(cfg.elites, samples);
    cfg.epsilon = 0;
    cfg.threads = threads;
    plan::ReachEvalConfig eval;
    eval.episodes = m == "sim_cem" ? std::min(episodes, 10) : episodes;
    eval.max_steps = qs ? 1 : static_cast<int>(args.number("max-steps-seq", 30));
    const auto s = plan::evaluateReach(hand, setting, plan::parseMethod(m), cfg, models, targets, eval);
    std::ostringstream row;
    row << header << hand_name << "," << settingName(setting) << "," << m << "," << samples << "," << iterations
        << "," << s.planning_samples << "," << s.success_rate << "," << s.reach_error_cm << "," << s.episodes << "\n";
    writeFileAtomically(cells / cellFileName(id), row.str());
    std::printf("ablation %s %s samples=%d iterations=%d success_rate=%.0f%% reach_error_cm=%.2f\n", tag.c_str(),
                m.c_str(), samples, iterations, s.success_rate, s.reach_error_cm);
    std::fflush(stdout);
  };
  if (selected) {
    run(*selected);
  } else {
    for (const auto& id : ids) run(id);
  }
  merge();
  std::printf("wrote %s\n", csv_path.c_str());
  return 0;
}

int evalReach(const Args& args, char** argv) {
  if (args.options.count("check")) {
    const std::string dir = args.get("check", "true");
    return checkStudy(args, dir == "true" ? "docs/results" : dir);
  }
  const fs::path out = args.get("out", "docs/results");
  const auto hands = splitList(args.get("hands", "robotiq,allegro,shadow,myohand"));
  const auto settings = splitList(args.get("settings", "quasi_static,sequential"));
  for (const auto& h : hands) loadHand(h);  // bad input fails before any work
  for (const auto& s : settings) parseSetting(s);
  for (const auto& m : splitList(args.get("methods", "fm_rs,fm_bgd,fm_cem,modex,sim_cem"))) {
    if (!isModelFreeMethod(m)) plan::parseMethod(m);  // unknown names: the error lists the known ones
  }
  if (args.number("episodes", 100) < 1) throw Error("--episodes must be >= 1");
  if (args.number("jobs", 2) < 1) throw Error("--jobs must be >= 1");
  const int threads = plannerThreads(args);  // bad input fails before any work
  plan::pinMathThreads(1);  // the planner's threads each run one GEMM stream
  fs::create_directories(out / "cells");
  fs::create_directories(out / "models");

  if (args.options.count("group")) {  // a child: one group
    const auto g = splitList(args.get("group", ""));
    return runGroup(args, g.at(0), parseSetting(g.at(1)), out);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const int jobs = static_cast<int>(args.number("jobs", 2));
  std::vector<std::pair<std::string, std::string>> groups;
  // the slowest groups (sequential, large hands) first, so the two cores finish together
  for (auto s = settings.rbegin(); s != settings.rend(); ++s) {
    for (auto h = hands.rbegin(); h != hands.rend(); ++h) groups.emplace_back(*h, *s);
  }
  std::vector<std::string> items;
  for (const auto& [h, s] : groups) items.push_back(h + "," + s);
  // a cluster: one (hand, setting) group per process (scripts/slurm/)
  if (listCells(args, items)) return 0;
  if (mergeOnly(args)) {
    mergeReport(out);
    std::printf("eval reach: merged %s and %s\n", (out / "reach.csv").c_str(), (out / "reach.md").c_str());
    return 0;
  }
  if (const auto cell = selectedCell(args, items)) {
    const auto g = splitList(*cell);
    const int rc = runGroup(args, g.at(0), parseSetting(g.at(1)), out);
    mergeReport(out);
    return rc;
  }
  if (threads * std::min<int>(jobs, static_cast<int>(items.size())) > plan::hardwareThreads()) {
    std::printf("eval reach: warning: %d jobs x %d planner threads > %d cores: the planners will share cores\n",
                jobs, threads, plan::hardwareThreads());
  }
  const int failures = runAsChildren(argv, "group", items, jobs);
  mergeReport(out);
  const double minutes = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60;
  std::printf("eval reach: %zu groups, %d failed, %.1f minutes with %d jobs; wrote %s and %s\n", groups.size(),
              failures, minutes, jobs, (out / "reach.csv").c_str(), (out / "reach.md").c_str());
  return failures ? 1 : 0;
}

}  // namespace modex::cli
