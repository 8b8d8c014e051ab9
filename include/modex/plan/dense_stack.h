// A trained MLP as preallocated GEMMs: the planners' forward passes (reach,
// gestures, in-hand) run through this, one instance per planner thread.
#pragma once
#include <torch/torch.h>

#include <vector>

#include "modex/learn/internal_model.h"
#include "modex/plan/parallel.h"

namespace modex::plan {

// A stack of Linear(+ReLU) layers evaluated into preallocated buffers; the
// first layer's input may come in parts (no concatenation per step).
class DenseStack {
 public:
  DenseStack() = default;
  // From a trained Mlp; `input_split` cuts the first layer's inputs into parts of these widths.
  // Each layer is one addmm into its buffer (the bias copied in, then the GEMM with beta 1)
  // and an in-place ReLU. (A plain GEMM and one fused bias+ReLU pass measured 1-9 % slower
  // here: OpenBLAS zero-fills C for beta 0, so the fusion saves no pass; docs/benchmarks.md.)
  DenseStack(learn::Mlp& net, const std::vector<int64_t>& input_split);
  // Folds an affine map of the input part `part` (x -> x * scale + shift) into the first layer.
  void foldInputAffine(size_t part, const torch::Tensor& scale, const torch::Tensor& shift);
  // Folds an affine map of the output (y -> y * scale + shift) into the last layer.
  void foldOutputAffine(const torch::Tensor& scale, const torch::Tensor& shift);
  // inputs: one [N, width] tensor per part -> the output buffer [N, outputs] (valid until the next call).
  // The buffers grow to the largest N seen and are reused for smaller ones.
  const torch::Tensor& run(const std::vector<torch::Tensor>& inputs);
  double flopsPerRow() const;
  int64_t outputs() const { return biases_.back().size(0); }
  // The same weights (shared, read-only) with buffers of its own: one per thread.
  DenseStack workspace() const;

 private:
  std::vector<torch::Tensor> first_parts_;  // [width_p, hidden_0], transposed weights
  std::vector<torch::Tensor> weights_t_, biases_;
  std::vector<torch::Tensor> storage_, views_;  // storage_: capacity rows; views_: the first rows_ of each
  int64_t capacity_ = 0, rows_ = 0;
};

}  // namespace modex::plan
