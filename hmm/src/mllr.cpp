// MLLR of the means (mllr.hpp).
#include "avmap/hmm/mllr.hpp"

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/linalg.hpp"
#include "mean_em.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <cmath>

namespace avmap::hmm {
namespace {

constexpr double kRidge = 1e-8;   // of a row's normal matrix's trace, toward the identity transform
constexpr int kMaxSweeps = 50;    // full covariances: row sweeps per M-step at most
constexpr double kSweepTolerance = 1e-12;

// Q(W) of the M-step (mllr.hpp), up to terms free of W.
double auxiliary(const Eigen::MatrixXd& w, const Eigen::MatrixXd& xi, const Eigen::VectorXd& n, const Eigen::MatrixXd& ps,
                 const std::vector<Eigen::MatrixXd>& p) {
  double q = 0.0;
  for (Eigen::Index k = 0; k < xi.cols(); ++k) {
    const Eigen::VectorXd m = w * xi.col(k);
    q += m.dot(ps.col(k)) - 0.5 * n(k) * m.dot(p[std::size_t(k)] * m);
  }
  return q;
}

// The M-step: W maximising Q by row updates from `w` (see mllr.hpp).
Eigen::MatrixXd maximize(Eigen::MatrixXd w, const Eigen::MatrixXd& xi, const Eigen::VectorXd& n, const Eigen::MatrixXd& ps,
                         const std::vector<Eigen::MatrixXd>& p, bool diagonal) {
  const Eigen::Index d = w.rows(), e = w.cols(), count = xi.cols();
  Eigen::MatrixXd m = w * xi;  // current adapted means, d × K
  double q = auxiliary(w, xi, n, ps, p);
  for (int sweep = 0; sweep < (diagonal ? 1 : kMaxSweeps); ++sweep) {
    for (Eigen::Index i = 0; i < d; ++i) {
      Eigen::MatrixXd g = Eigen::MatrixXd::Zero(e, e);
      Eigen::VectorXd z = Eigen::VectorXd::Zero(e);
      for (Eigen::Index k = 0; k < count; ++k) {
        if (n(k) <= 0.0) continue;
        const Eigen::MatrixXd& pk = p[std::size_t(k)];
        const double pii = pk(i, i);
        g.noalias() += (n(k) * pii) * xi.col(k) * xi.col(k).transpose();
        // (P_k s_k)_i − n_k Σ_{j≠i} (P_k)_ij m_jk, with m_ik's own term taken out.
        const double coupling = diagonal ? 0.0 : pk.row(i).dot(m.col(k)) - pii * m(i, k);
        z += (ps(i, k) - n(k) * coupling) * xi.col(k);
      }
      Eigen::VectorXd identity_row = Eigen::VectorXd::Zero(e);
      identity_row(i) = 1.0;
      const double ridge = kRidge * std::max(g.trace(), 1e-300) / double(e);
      g.diagonal().array() += ridge;
      z += ridge * identity_row;
      w.row(i) = kernels::cholesky(g, fmt::format("MLLR: the normal equations of row {}", i)).solve(z).transpose();
      m.row(i) = w.row(i) * xi;
    }
    const double next = auxiliary(w, xi, n, ps, p);
    const double gain = next - q;
    q = next;
    if (gain <= kSweepTolerance * std::abs(q)) break;
  }
  return w;
}

}  // namespace

void validate(const MllrOptions& o, std::string_view who) {
  if (o.max_iterations < 1) fail("{}: MLLR needs at least one iteration, got {}", who, o.max_iterations);
  if (!(o.tolerance >= 0.0)) fail("{}: MLLR tolerance must be ≥ 0, got {}", who, o.tolerance);
  if (!(o.posterior_threshold >= 0.0 && o.posterior_threshold < 1.0))
    fail("{}: MLLR posterior threshold must be in [0, 1), got {}", who, o.posterior_threshold);
}

MllrResult mllr_means(const GmmHmm& model, const SequenceSet& data, const MllrOptions& options) {
  validate(model, "MLLR");
  if (data.dim() != model.dim) fail("MLLR: {}-dimensional features for a {}-dimensional model", data.dim(), model.dim);
  validate(options, "MLLR");
  const Eigen::Index d = model.dim, count = model.components();
  const std::vector<Eigen::MatrixXd> p = model.component_precisions("MLLR");
  Eigen::MatrixXd xi(d + 1, count);  // ξ_k = [μ_k; 1], the trained means
  xi.topRows(d) = model.means;
  xi.row(d).setOnes();
  MllrResult r;
  r.transform = Eigen::MatrixXd::Zero(d, d + 1);
  r.transform.leftCols(d).setIdentity();
  GmmHmm current = model;
  const detail::MeanEmTrace t = detail::mean_em(
      current, data, {options.max_iterations, options.tolerance, options.posterior_threshold, options.threads},
      "MLLR: the log-likelihood", [](const GmmHmm&) { return 0.0; },
      [&](const ComponentStatistics& s, GmmHmm& m) {
        Eigen::VectorXd n(count);
        Eigen::MatrixXd ps(d, count);  // P_k s_k
        for (Eigen::Index k = 0; k < count; ++k) {
          n(k) = s.occupancy(int(k));
          ps.col(k) = n(k) > 0.0 ? Eigen::VectorXd(p[std::size_t(k)] * (n(k) * s.means.col(k))) : Eigen::VectorXd::Zero(d);
        }
        r.transform = maximize(r.transform, xi, n, ps, p, model.covariance == CovarianceType::diagonal);
        m.means = r.transform * xi;
      });
  r.means = current.means;
  r.log_likelihoods = t.objectives;
  r.iterations = t.iterations;
  r.converged = t.converged;
  r.decreases = t.decreases;
  return r;
}

namespace {

// L_k of every component's covariance (diagonal: the standard deviations).
std::vector<Eigen::MatrixXd> cholesky_factors(const GmmHmm& model) {
  std::vector<Eigen::MatrixXd> l;
  for (int k = 0; k < model.components(); ++k) {
    if (model.covariance == CovarianceType::diagonal) {
      l.push_back(model.variances.col(k).cwiseSqrt().asDiagonal());
    } else {
      l.push_back(kernels::cholesky(model.covariances[std::size_t(k)], fmt::format("MLLR: the covariance of component {}", k)).matrixL());
    }
  }
  return l;
}

void check_variance_transform(const GmmHmm& model, const Eigen::MatrixXd& h) {
  if (h.rows() != model.dim || h.cols() != model.dim) fail("MLLR: a {}×{} variance transform for a {}-dimensional model", h.rows(), h.cols(), model.dim);
  if (!h.allFinite()) fail("MLLR: the variance transform holds a NaN or infinite value");
  if (model.covariance == CovarianceType::diagonal && !h.isDiagonal(0.0))
    fail("MLLR: a full variance transform for a diagonal-covariance model");
}

}  // namespace

GmmHmm with_variance_transform(const GmmHmm& model, const Eigen::MatrixXd& h) {
  check_variance_transform(model, h);
  GmmHmm m = model;
  const std::vector<Eigen::MatrixXd> l = cholesky_factors(model);
  for (int k = 0; k < model.components(); ++k) {
    const Eigen::MatrixXd u = l[std::size_t(k)] * h * l[std::size_t(k)].transpose();
    if (m.covariance == CovarianceType::diagonal) m.variances.col(k) = u.diagonal();
    else m.covariances[std::size_t(k)] = 0.5 * (u + u.transpose());
  }
  return m;
}

MllrVarianceResult mllr_variances(const GmmHmm& model, const SequenceSet& data, const MllrOptions& options) {
  validate(model, "MLLR");
  if (data.dim() != model.dim) fail("MLLR: {}-dimensional features for a {}-dimensional model", data.dim(), model.dim);
  validate(options, "MLLR");
  const Eigen::Index d = model.dim, count = model.components();
  const bool diagonal = model.covariance == CovarianceType::diagonal;
  const std::vector<Eigen::MatrixXd> l = cholesky_factors(model);
  MllrVarianceResult r;
  r.transform = Eigen::MatrixXd::Identity(d, d);
  GmmHmm current = model;
  detail::MeanEmOptions em{options.max_iterations, options.tolerance, options.posterior_threshold, options.threads};
  em.statistics = model.covariance;
  const detail::MeanEmTrace t = detail::mean_em(
      current, data, em, "MLLR: the log-likelihood", [](const GmmHmm&) { return 0.0; },
      [&](const ComponentStatistics& s, GmmHmm& m) {
        // H = Σ_k L_k⁻¹ S_k L_k⁻ᵀ / Σ_k n_k, S_k the scatter about μ̂_k: n_k (C_k + (x̄_k − μ̂_k)(x̄_k − μ̂_k)ᵀ).
        Eigen::MatrixXd h = Eigen::MatrixXd::Zero(d, d);
        double total = 0.0;
        for (Eigen::Index k = 0; k < count; ++k) {
          const double n = s.occupancy(k);
          if (!(n > 0.0)) continue;
          const Eigen::VectorXd offset = s.means.col(k) - model.means.col(k);
          Eigen::MatrixXd scatter = offset * offset.transpose();
          if (diagonal) scatter.diagonal() += s.variances.col(k);
          else scatter += s.covariances[std::size_t(k)];
          const auto lk = l[std::size_t(k)].triangularView<Eigen::Lower>();
          const Eigen::MatrixXd y = lk.solve(lk.solve(n * scatter).transpose());  // L⁻¹ S L⁻ᵀ (S symmetric)
          h += y;
          total += n;
        }
        if (!(total > 0.0)) fail("MLLR: no frame has a component posterior above the threshold");
        h /= total;
        h = 0.5 * (h + h.transpose());
        if (diagonal) h = Eigen::MatrixXd(h.diagonal().asDiagonal());
        r.transform = h;
        m = with_variance_transform(model, h);
      });
  r.log_likelihoods = t.objectives;
  r.iterations = t.iterations;
  r.converged = t.converged;
  r.decreases = t.decreases;
  return r;
}

CrossModalHmm with_audio_variance_transform(const CrossModalHmm& mapper, const Eigen::MatrixXd& h) {
  check_variance_transform(mapper.audio, h);
  // H^½ (symmetric) by its eigendecomposition; M_k = L_k H^½ L_k⁻¹ about each mean.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e(h);
  if (e.info() != Eigen::Success || !(e.eigenvalues().minCoeff() > 0.0)) fail("MLLR: the variance transform is not positive definite");
  const Eigen::MatrixXd root = e.eigenvectors() * e.eigenvalues().cwiseSqrt().asDiagonal() * e.eigenvectors().transpose();
  const Eigen::Index a = mapper.audio_dim;
  std::vector<Eigen::MatrixXd> maps;
  for (const Eigen::MatrixXd& l : cholesky_factors(mapper.audio)) {
    Eigen::MatrixXd map = l * root * l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(a, a));
    if (mapper.audio.covariance == CovarianceType::diagonal) map = Eigen::MatrixXd(map.diagonal().asDiagonal());  // exactly diagonal
    maps.push_back(std::move(map));
  }
  return with_audio_maps(mapper, maps, mapper.audio.means);
}

}  // namespace avmap::hmm
