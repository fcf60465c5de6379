// The means-only EM loop of MAP and MLLR (mean_em.hpp).
#include "mean_em.hpp"

#include "avmap/kernels/error.hpp"

#include <cmath>
#include <numeric>

namespace avmap::hmm::detail {

MeanEmTrace mean_em(GmmHmm& current, const SequenceSet& data, const MeanEmOptions& options, std::string_view what,
                    const std::function<double(const GmmHmm&)>& extra,
                    const std::function<void(const ComponentStatistics&, GmmHmm&)>& update) {
  MeanEmTrace r;
  for (;;) {
    const Posteriors post = posteriors(current, data, options.threads);
    const double objective = std::accumulate(post.log_likelihoods.begin(), post.log_likelihoods.end(), 0.0) + extra(current);
    if (!std::isfinite(objective)) fail("{} is not finite after {} iterations", what, r.iterations);
    r.objectives.push_back(objective);
    if (r.objectives.size() > 1) {
      const double previous = r.objectives[r.objectives.size() - 2], change = objective - previous;
      if (change < -kLikelihoodSlack * std::abs(previous)) ++r.decreases;
      else if (change <= options.tolerance * std::abs(previous)) {
        r.converged = true;
        break;
      }
    }
    if (r.iterations == options.max_iterations) break;
    update(component_statistics(data, post.components, options.statistics, options.posterior_threshold, options.threads),
           current);
    ++r.iterations;
  }
  return r;
}

}  // namespace avmap::hmm::detail
