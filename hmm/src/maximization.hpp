// Baum-Welch's M-step (Rabiner 1989 eqs. 40a–c, 52–54) and the covariance factors the next E-step needs.
#pragma once

#include "avmap/hmm/baum_welch.hpp"

#include <string>
#include <vector>

namespace avmap::hmm::detail {

// Cholesky factors of every covariance (repairing singular ones), in parallel over components; what was
// repaired goes to `events`, in component order. Empty for diagonal models (whose variances are repaired
// in place).
std::vector<Eigen::MatrixXd> factor_all(GmmHmm& model, std::vector<std::string>& events);

// The M-step in place, from the reduced statistics: initial and transition counts, each component's
// statistics, regularised against the global `variance` (options.regularization); empty components are
// re-seeded by splitting the heaviest of their state, empty states keep their parameters. What it repaired
// goes to `events`.
void maximize(GmmHmm& model, const ComponentStatistics& stats, const Eigen::MatrixXd& transitions, const Eigen::VectorXd& initial,
              const Eigen::VectorXd& variance, const TrainingOptions& options, std::vector<std::string>& events);

}  // namespace avmap::hmm::detail
