// MAP adaptation of the means (map_adaptation.hpp).
#include "avmap/hmm/map_adaptation.hpp"

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"
#include "mean_em.hpp"

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include <cmath>

namespace avmap::hmm {
using detail::mean_em;
using detail::MeanEmTrace;

namespace {

// Σ_k log N(μ̂_k; μ_k, U_k/τ) up to terms free of μ̂: −τ/2 Σ_k (μ̂_k − μ_k)ᵀ U_k⁻¹ (μ̂_k − μ_k).
double log_prior(const GmmHmm& trained, const Eigen::MatrixXd& means, double tau) {
  if (tau == 0.0) return 0.0;
  double s = 0.0;
  for (int k = 0; k < trained.components(); ++k) {
    const Eigen::VectorXd e = means.col(k) - trained.means.col(k);
    if (trained.covariance == CovarianceType::diagonal) {
      s += (e.array().square() / trained.variances.col(k).array()).sum();
    } else {
      const auto llt = kernels::cholesky(trained.covariances[std::size_t(k)], fmt::format("MAP: covariance of component {}", k));
      s += e.dot(llt.solve(e));
    }
  }
  return -0.5 * tau * s;
}

}  // namespace

void validate(const MapOptions& o, std::string_view who) {
  if (!std::isfinite(o.prior_weight) || o.prior_weight < 0.0) fail("{}: the MAP prior weight τ must be ≥ 0, got {}", who, o.prior_weight);
  if (o.max_iterations < 1) fail("{}: MAP needs at least one iteration, got {}", who, o.max_iterations);
  if (!(o.tolerance >= 0.0)) fail("{}: MAP tolerance must be ≥ 0, got {}", who, o.tolerance);
}

MapResult map_means(const GmmHmm& model, const SequenceSet& data, const MapOptions& options) {
  validate(model, "MAP");
  if (data.dim() != model.dim) fail("MAP: {}-dimensional features for a {}-dimensional model", data.dim(), model.dim);
  validate(options, "MAP");
  const double tau = options.prior_weight;
  GmmHmm current = model;
  const MeanEmTrace t = mean_em(
      current, data, {options.max_iterations, options.tolerance, options.posterior_threshold, options.threads}, "MAP: the objective",
      [&](const GmmHmm& m) { return log_prior(model, m.means, tau); },
      [&](const ComponentStatistics& s, GmmHmm& m) {
        for (int k = 0; k < model.components(); ++k) {
          const double n = s.occupancy(k);
          if (n + tau <= 0.0) continue;  // τ = 0 and no data: the trained mean
          m.means.col(k) = (tau * model.means.col(k) + n * s.means.col(k)) / (tau + n);
        }
      });
  MapResult r;
  r.means = current.means;
  r.objectives = t.objectives;
  r.iterations = t.iterations;
  r.converged = t.converged;
  r.decreases = t.decreases;
  return r;
}

CrossModalHmm with_audio_means(const CrossModalHmm& mapper, const Eigen::MatrixXd& audio_means) {
  if (audio_means.rows() != mapper.audio_dim || audio_means.cols() != mapper.audio.components())
    fail("MAP: {}×{} audio means for a mapper with {} audio dimensions and {} components", audio_means.rows(), audio_means.cols(),
         mapper.audio_dim, mapper.audio.components());
  if (!audio_means.allFinite()) fail("MAP: the adapted audio means hold a NaN or infinite value");
  CrossModalHmm m = mapper;
  m.audio.means = audio_means;
  if (is_joint(m.method)) m.joint.means.topRows(m.audio_dim) = audio_means;
  m.synthesis_cache.reset();
  m.prepare();
  return m;
}

}  // namespace avmap::hmm
