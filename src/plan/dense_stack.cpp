#include "modex/plan/dense_stack.h"

#include "modex/core/error.h"

namespace modex::plan {

DenseStack::DenseStack(learn::Mlp& net, const std::vector<int64_t>& split) {
  torch::NoGradGuard no_grad;
  auto& layers = net->layers;
  for (size_t i = 0; i < layers->size(); ++i) {
    auto lin = layers[i]->as<torch::nn::Linear>();
    weights_t_.push_back(lin->weight.detach().t().contiguous().clone());
    biases_.push_back(lin->bias.detach().clone());
  }
  int64_t at = 0;
  for (int64_t w : split) {
    first_parts_.push_back(weights_t_[0].slice(0, at, at + w).contiguous());
    at += w;
  }
  if (at != weights_t_[0].size(0)) throw Error("DenseStack: the input split does not cover the first layer");
}

void DenseStack::foldInputAffine(size_t part, const torch::Tensor& scale, const torch::Tensor& shift) {
  // W (x * s + b) = (W diag s) x + W b; weights are stored transposed, [in, out]
  biases_[0] = biases_[0] + shift.matmul(first_parts_[part]);
  first_parts_[part] = (first_parts_[part] * scale.unsqueeze(1)).contiguous();
}

void DenseStack::foldOutputAffine(const torch::Tensor& scale, const torch::Tensor& shift) {
  weights_t_.back() = (weights_t_.back() * scale.unsqueeze(0)).contiguous();
  biases_.back() = biases_.back() * scale + shift;
  if (weights_t_.size() == 1) {  // one layer: the first parts are that layer
    for (auto& p : first_parts_) p = (p * scale.unsqueeze(0)).contiguous();
  }
}

const torch::Tensor& DenseStack::run(const std::vector<torch::Tensor>& inputs) {
  const int64_t n = inputs[0].size(0);
  if (n > capacity_) {
    storage_.clear();
    for (const auto& w : weights_t_) storage_.push_back(torch::empty({n, w.size(1)}));
    capacity_ = n;
    rows_ = -1;
  }
  if (n != rows_) {  // views of the first n rows: no allocation of activations
    views_.clear();
    for (const auto& s : storage_) views_.push_back(s.narrow(0, 0, n));
    rows_ = n;
  }
  const size_t layers = weights_t_.size();
  torch::addmm_out(views_[0], biases_[0], inputs[0], first_parts_[0]);
  for (size_t p = 1; p < inputs.size(); ++p) views_[0].addmm_(inputs[p], first_parts_[p]);
  for (size_t l = 1; l < layers; ++l) {
    views_[l - 1].relu_();
    torch::addmm_out(views_[l], biases_[l], views_[l - 1], weights_t_[l]);
  }
  return views_.back();
}

DenseStack DenseStack::workspace() const {
  DenseStack w;
  w.first_parts_ = first_parts_;
  w.weights_t_ = weights_t_;
  w.biases_ = biases_;
  return w;
}

double DenseStack::flopsPerRow() const {
  double f = 0;
  for (const auto& w : weights_t_) f += 2.0 * w.size(0) * w.size(1);
  return f;
}

}  // namespace modex::plan
