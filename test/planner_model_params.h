// For rostests: models trained in the test, written to files in `dir` and named to
// planner nodes by their ~forward_model and ~inverse_model parameters.
#pragma once
#include <ros/ros.h>

#include <filesystem>
#include <string>
#include <vector>

#include "modex/plan/reach_planner.h"

namespace modex::testing {

inline void giveModelsToPlanners(const plan::ModelSet& models, const std::filesystem::path& dir,
                                 const std::vector<std::string>& planners) {
  std::filesystem::create_directories(dir);
  for (const auto& [kind, model] : {std::make_pair(learn::ModelKind::kForward, models.forward),
                                    std::make_pair(learn::ModelKind::kInverse, models.inverse)}) {
    const std::string path = (dir / (learn::modelKindName(kind) + ".modex")).string();
    learn::ModelInfo info = model->info();
    learn::saveModel(path, info, model->net());
    for (const auto& p : planners) ros::param::set(p + "/" + learn::modelKindName(kind) + "_model", path);
  }
}

}  // namespace modex::testing
