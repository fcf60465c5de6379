#include "random_model.hpp"

#include <algorithm>
#include <cmath>

namespace avmap::bench {

hmm::GmmHmm random_model(int n, int m, int d, double mean_scale, std::mt19937_64& rng) {
  hmm::GmmHmm model = hmm::make_model(n, m, d, hmm::CovarianceType::full, hmm::Topology::ergodic);
  std::normal_distribution<double> normal;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) model.log_transition(i, j) = std::log(i == j ? 0.8 : 0.2 / std::max(n - 1, 1));
  if (n == 1) model.log_transition(0, 0) = 0.0;
  for (int k = 0; k < n * m; ++k) {
    Eigen::MatrixXd b(d, d);
    for (int r = 0; r < d; ++r) {
      model.means(r, k) = mean_scale * normal(rng);
      for (int c = 0; c < d; ++c) b(r, c) = 0.3 * normal(rng);
    }
    model.covariances[std::size_t(k)] = b * b.transpose() + Eigen::MatrixXd::Identity(d, d);
  }
  return model;
}

}  // namespace avmap::bench
