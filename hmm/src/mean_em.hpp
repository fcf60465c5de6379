// The EM loop that MAP (map_adaptation.cpp), MLLR (mllr.cpp) and CMLLR's regression classes (cmllr.cpp)
// share: each moves only the Gaussians of a model (the means; MLLR's variance transform the covariances;
// the classes' model-space transforms both), so each iteration is the component
// posteriors under the current model, an objective judged as Baum-Welch judges its log-likelihood, and
// an M-step from the component statistics.
#pragma once

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"

#include <functional>
#include <string_view>
#include <vector>

namespace avmap::hmm::detail {

struct MeanEmOptions {
  int max_iterations = 20;
  double tolerance = 1e-6;  // on the relative increase of the objective
  double posterior_threshold = 1e-10;
  int threads = 0;
  CovarianceType statistics = CovarianceType::diagonal;  // the second moments the M-step needs
};

struct MeanEmTrace {
  std::vector<double> objectives;  // at each E-step (the first: the means `current` came in with)
  int iterations = 0;              // M-steps done
  bool converged = false;
  int decreases = 0;               // beyond kLikelihoodSlack (EM must not)
};

// Until the objective rises by at most `tolerance` (relative; converged) or max_iterations M-steps are
// done: objective = log p(X | current) + extra(current); a fall beyond kLikelihoodSlack is counted, never
// convergence; `update` sets current's means (or covariances) from the statistics of the posteriors under current. A
// non-finite objective fails as "<what> is not finite after N iterations".
MeanEmTrace mean_em(GmmHmm& current, const SequenceSet& data, const MeanEmOptions& options, std::string_view what,
                    const std::function<double(const GmmHmm&)>& extra,
                    const std::function<void(const ComponentStatistics&, GmmHmm&)>& update);

}  // namespace avmap::hmm::detail
