#include "avmap/hmm/sample.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"

#include <Eigen/Cholesky>

namespace avmap::hmm {
namespace {
int draw(const Eigen::Ref<const Eigen::VectorXd>& log_p, std::mt19937_64& rng) {
  const double u = std::uniform_real_distribution<double>(0.0, 1.0)(rng);
  double c = 0.0;
  for (Eigen::Index i = 0; i < log_p.size(); ++i) {
    c += std::exp(log_p(i));
    if (u < c) return int(i);
  }
  for (Eigen::Index i = log_p.size() - 1; i >= 0; --i)
    if (std::isfinite(log_p(i))) return int(i);
  return 0;
}
}  // namespace

SampledSequence sample(const GmmHmm& model, Eigen::Index length, std::mt19937_64& rng) {
  validate(model, "sample");
  if (length < 1) fail("sample: length must be at least 1, got {}", length);
  std::vector<Eigen::MatrixXd> factors;
  for (int k = 0; k < model.components(); ++k)
    factors.push_back(kernels::cholesky(model.covariance_of(k), fmt::format("sample: covariance of component {}", k)).matrixL());
  SampledSequence out;
  out.frames.resize(length, model.dim);
  std::normal_distribution<double> normal;
  int state = draw(model.log_initial, rng);
  for (Eigen::Index t = 0; t < length; ++t) {
    if (t > 0) state = draw(model.log_transition.row(state).transpose(), rng);
    const int m = draw(model.log_weights.row(state).transpose(), rng);
    const int k = state * model.mixtures + m;
    Eigen::VectorXd z(model.dim);
    for (int i = 0; i < model.dim; ++i) z(i) = normal(rng);
    out.frames.row(t) = (model.means.col(k) + factors[std::size_t(k)] * z).transpose();
    out.states.push_back(state);
    out.components.push_back(m);
  }
  return out;
}

}  // namespace avmap::hmm
