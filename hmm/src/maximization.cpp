// Baum-Welch's M-step (maximization.hpp).
#include "maximization.hpp"

#include "avmap/kernels/regularize.hpp"

#include <tbb/parallel_for.h>

#include <cmath>

namespace avmap::hmm::detail {

std::vector<Eigen::MatrixXd> factor_all(GmmHmm& model, std::vector<std::string>& events) {
  const int k_count = model.components();
  std::vector<Eigen::MatrixXd> lower;
  if (model.covariance != CovarianceType::full) {
    for (int k = 0; k < k_count; ++k) {
      const int repaired = kernels::repair_variances(model.variances.col(k));
      if (repaired > 0) events.push_back(fmt::format("component {}: {} variance(s) raised to the minimum", k, repaired));
    }
    return lower;
  }
  lower.resize(std::size_t(k_count));
  std::vector<double> jitter(std::size_t(k_count), 0.0);
  tbb::parallel_for(0, k_count, [&](int k) {
    kernels::CovarianceFactor f = kernels::factor_covariance(model.covariances[std::size_t(k)]);
    jitter[std::size_t(k)] = f.jitter;
    lower[std::size_t(k)] = std::move(f.lower);
  });
  for (int k = 0; k < k_count; ++k)
    if (jitter[std::size_t(k)] > 0.0)
      events.push_back(fmt::format("component {}: covariance was singular; added {:.3g} to its diagonal", k, jitter[std::size_t(k)]));
  return lower;
}

void maximize(GmmHmm& model, const ComponentStatistics& stats, const Eigen::MatrixXd& transitions,
              const Eigen::VectorXd& initial, const Eigen::VectorXd& variance, const TrainingOptions& options,
              std::vector<std::string>& events) {
  const int n = model.states;
  const int m = model.mixtures;
  const bool full = model.covariance == CovarianceType::full;
  if (options.update_initial) model.log_initial = (initial / initial.sum()).array().log();
  if (options.update_transitions) {
    for (int i = 0; i < n; ++i) {
      const double out = transitions.row(i).sum();
      if (out > 0.0)
        model.log_transition.row(i) = (transitions.row(i) / out).array().log();
      else
        events.push_back(fmt::format("state {}: no expected transitions out; kept its transition row", i));
    }
  }
  int floored = 0;
  for (int j = 0; j < n; ++j) {
    const double state_occupancy = stats.occupancy.segment(j * m, m).sum();
    if (state_occupancy < options.min_occupancy) {
      events.push_back(fmt::format("state {}: occupancy {:.3g}; kept its parameters", j, state_occupancy));
      continue;
    }
    if (options.update_weights)
      for (int c = 0; c < m; ++c) model.log_weights(j, c) = std::log(stats.occupancy(j * m + c) / state_occupancy);
    for (int c = 0; c < m; ++c) {
      const int k = j * m + c;
      if (stats.occupancy(k) < options.min_occupancy) continue;  // re-seeded below
      if (options.update_means) model.means.col(k) = stats.means.col(k);
      if (!options.update_covariances) continue;
      if (full) {
        model.covariances[std::size_t(k)] = stats.covariances[std::size_t(k)];
        floored += kernels::regularize_covariance(model.covariances[std::size_t(k)], variance, options.regularization, stats.occupancy(k));
      } else {
        model.variances.col(k) = stats.variances.col(k);
        floored += kernels::regularize_variances(model.variances.col(k), variance, options.regularization);
      }
    }
    // Re-seed empty components by splitting the heaviest one of the state.
    for (int c = 0; c < m; ++c) {
      const int k = j * m + c;
      if (stats.occupancy(k) >= options.min_occupancy) continue;
      Eigen::Index heaviest = 0;
      stats.occupancy.segment(j * m, m).maxCoeff(&heaviest);
      const int h = j * m + int(heaviest);
      const Eigen::VectorXd spread = model.covariance_of(h).diagonal().cwiseSqrt();
      model.means.col(k) = model.means.col(h) + 0.2 * spread;
      model.means.col(h) -= 0.2 * spread;
      if (full) model.covariances[std::size_t(k)] = model.covariances[std::size_t(h)];
      else model.variances.col(k) = model.variances.col(h);
      const double half = model.log_weights(j, int(heaviest)) - std::log(2.0);
      model.log_weights(j, int(heaviest)) = half;
      model.log_weights(j, c) = half;
      const double norm = std::log(exp_exact(model.log_weights.row(j)).sum());
      model.log_weights.row(j).array() -= norm;
      events.push_back(fmt::format("state {}, mixture {}: occupancy {:.3g}; re-seeded by splitting mixture {}", j, c,
                                   stats.occupancy(k), heaviest));
    }
  }
  if (floored > 0) events.push_back(fmt::format("variance floor raised {} diagonal entries", floored));
}

}  // namespace avmap::hmm::detail
