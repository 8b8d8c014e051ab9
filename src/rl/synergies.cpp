#include "modex/rl/synergies.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <random>

#include "modex/core/error.h"

namespace modex::rl {

namespace {
// (W W^T)^(-1/2) W: FastICA's symmetric decorrelation.
Eigen::MatrixXd decorrelate(const Eigen::MatrixXd& w) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(w * w.transpose());
  const Eigen::VectorXd inv_sqrt = es.eigenvalues().cwiseMax(1e-12).cwiseSqrt().cwiseInverse();
  return es.eigenvectors() * inv_sqrt.asDiagonal() * es.eigenvectors().transpose() * w;
}
}  // namespace

SynergyMap extractSynergies(const Eigen::MatrixXf& actions_f, const SynergyConfig& config) {
  const long n = actions_f.rows();
  const int a = static_cast<int>(actions_f.cols());
  if (a <= 0 || n < 2 * a) {
    throw Error("synergies need at least " + std::to_string(2 * std::max(a, 1)) + " recorded actions of " +
                std::to_string(a) + " values; got " + std::to_string(n));
  }
  if (!actions_f.allFinite()) throw Error("synergies: a recorded action is not finite");
  if (config.count < 0 || config.count > a) throw Error("synergies: count must be in [0, " + std::to_string(a) + "]");
  if (!(config.variance > 0 && config.variance <= 1)) throw Error("synergies: variance must be in (0, 1]");
  if (!(config.phi >= 0 && config.phi <= 1)) throw Error("synergies: phi must be in [0, 1]");
  const Eigen::MatrixXd x = actions_f.cast<double>();
  const Eigen::RowVectorXd mean = x.colwise().mean();
  const Eigen::MatrixXd centred = x.rowwise() - mean;
  const Eigen::MatrixXd cov = centred.transpose() * centred / static_cast<double>(n - 1);

  // PCA: eigenvectors of the covariance, largest first
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> pca(cov);
  const Eigen::VectorXd values = pca.eigenvalues().reverse().cwiseMax(0);
  const Eigen::MatrixXd vectors = pca.eigenvectors().rowwise().reverse();  // A x A, columns = components
  const double total = values.sum();
  if (!(total > 1e-12)) throw Error("synergies: the recorded actions do not vary");
  std::vector<double> cumulative(a);
  double acc = 0;
  for (int i = 0; i < a; ++i) cumulative[i] = (acc += values[i]) / total;
  int k = config.count;
  if (k == 0) {
    k = 1;
    while (k < a && cumulative[k - 1] < config.variance) ++k;
  }
  const Eigen::MatrixXd components = vectors.leftCols(k);    // A x k
  const Eigen::MatrixXd scores = centred * components;      // N x k, PCA's transform

  // FastICA (symmetric, logcosh, as sklearn's default) on the whitened scores
  const Eigen::VectorXd score_sd = values.head(k).cwiseMax(1e-12).cwiseSqrt();
  const Eigen::MatrixXd z = scores * score_sd.cwiseInverse().asDiagonal();  // N x k, white
  std::mt19937_64 rng(config.seed);
  std::normal_distribution<double> g(0, 1);
  Eigen::MatrixXd w(k, k);
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) w(i, j) = g(rng);
  w = decorrelate(w);
  for (int it = 0; it < config.ica_iterations; ++it) {
    const Eigen::MatrixXd wx = z * w.transpose();  // N x k
    const Eigen::MatrixXd gwx = wx.array().tanh().matrix();
    const Eigen::RowVectorXd g_prime = (1 - gwx.array().square()).matrix().colwise().mean();
    const Eigen::MatrixXd w_new = decorrelate(gwx.transpose() * z / static_cast<double>(n) - g_prime.asDiagonal() * w);
    const double change = ((w_new * w.transpose()).diagonal().cwiseAbs().array() - 1).abs().maxCoeff();
    w = w_new;
    if (change < config.ica_tolerance) break;
  }
  // sources s = W D^-1 (scores): unmixing of the PCA scores
  const Eigen::MatrixXd unmix = w * score_sd.cwiseInverse().asDiagonal();  // k x k
  const Eigen::MatrixXd sources = scores * unmix.transpose();               // N x k
  const Eigen::RowVectorXd lo = sources.colwise().minCoeff(), hi = sources.colwise().maxCoeff();

  // decoding: y in [-1, 1]^k -> source = lo + (y + 1)/2 (hi - lo) -> score = unmix^-1 source -> action
  const Eigen::MatrixXd mix = unmix.inverse();  // k x k
  const Eigen::VectorXd half = ((hi - lo) / 2).transpose().cwiseMax(1e-9);
  const Eigen::VectorXd mid = ((hi + lo) / 2).transpose();
  const Eigen::MatrixXd decode = components * mix * half.asDiagonal();   // A x k
  const Eigen::VectorXd offset = mean.transpose() + components * mix * mid;

  SynergyMap m;
  m.count = k;
  m.phi = config.phi;
  m.decode = decode.cast<float>();
  m.offset = offset.cast<float>();
  m.explained_variance.assign(cumulative.begin(), cumulative.begin() + k);
  return m;
}

Eigen::MatrixXf synergyActivations(const SynergyMap& map, const Eigen::MatrixXf& actions) {
  if (map.count == 0) throw Error("no synergies");
  if (actions.cols() != map.decode.rows()) throw Error("synergy activations: actions of the wrong width");
  // least squares: y = pinv(decode) (a - offset)
  const Eigen::MatrixXd d = map.decode.cast<double>();
  const Eigen::MatrixXd pinv = (d.transpose() * d).inverse() * d.transpose();
  const Eigen::MatrixXd centred = actions.cast<double>().rowwise() - map.offset.cast<double>().transpose();
  return (centred * pinv.transpose()).cast<float>();
}

}  // namespace modex::rl
