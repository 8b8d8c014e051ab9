// Adam's moments and step count in a torch archive, by parameter index: a
// checkpoint must not depend on the tensor addresses libtorch's own optimizer
// archive keys by, since it is restored into a freshly built network.
// Shared by the reach trainer and the in-hand learner (modex_learn internal).
#pragma once
#include <torch/torch.h>

namespace modex::learn::detail {
void saveAdam(torch::optim::Adam& opt, torch::serialize::OutputArchive* out);
void loadAdam(torch::optim::Adam& opt, torch::serialize::InputArchive& in);
}  // namespace modex::learn::detail
