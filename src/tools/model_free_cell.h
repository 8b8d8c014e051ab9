// The reach study's model-free cells (issue 17): SAC and SAR trained on the
// reach task, then evaluated like the model-based methods (cmd_rl.cpp).
#pragma once
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "cli_args.h"
#include "modex/core/dataset.h"
#include "modex/core/sim_hand.h"
#include "modex/plan/reach_eval.h"

namespace modex::cli {

bool isModelFreeMethod(const std::string& name);  // "sac" | "sar"

struct ModelFreeCellResult {
  plan::ReachSummary summary;
  long train_transitions = 0;  // every environment step it took, play phase included
};

// Trains (or resumes) in <out>/rl_runs/<hand>_<setting>_<method>/, writes the
// learning curve to <out>/rl_curves/<hand>_<setting>_<method>.csv and the
// policy to <out>/models/<hand>_<setting>_<method>.modex, evaluates on `targets`.
// `data`: the model-based methods' exploration data of this cell (the
// observation normaliser, the training targets and the budget: --rl-ratio x its size).
ModelFreeCellResult runModelFreeCell(const Args& args, const HandDescription& hand,
                                     std::shared_ptr<const SimModel> sim, Setting setting, const TransitionSet& data,
                                     const std::vector<torch::Tensor>& targets, const std::string& method,
                                     const std::filesystem::path& out);

}  // namespace modex::cli
