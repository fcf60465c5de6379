// A joint model's precisions in the form of HMMI's EM (joint_precisions.hpp).
#include "joint_precisions.hpp"

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"
#include "avmap/kernels/simd.hpp"

#include <Eigen/Cholesky>

#include <cmath>
#include <numbers>

namespace avmap::hmm::detail {

JointPrecisions::JointPrecisions(const GmmHmm& joint, int d)
    : audio_dim_(d), observed_dim_(joint.dim - d), components_(joint.components()), mixtures_(joint.mixtures),
      blocks_((joint.components() + kLanes - 1) / kLanes), audio_marginal_(marginal(joint, 0, d), DensityForm::automatic, "HMMI: audio model"),
      chain_(make_chain(joint)) {
  const int kv = observed_dim_;
  const Eigen::Index blocked = Eigen::Index(blocks_) * kLanes * kv;
  stacked_ya_.setZero(d, blocked);
  ya_means_.setZero(blocked);
  observed_means_.setZero(blocked);
  inverse_yy_.setZero(blocked * kv);
  base_constant_.resize(components_);
  RowMatrix e_weights(packed() + kv, components_), m_weights(components_, packed() + kv);
  const auto log_det = [](const Eigen::LLT<Eigen::MatrixXd>& llt) { return 2.0 * llt.matrixLLT().diagonal().array().log().sum(); };
  for (int k = 0; k < components_; ++k) {
    const Eigen::MatrixXd u = joint.covariance_of(k);
    const Eigen::LLT<Eigen::MatrixXd> whole = kernels::cholesky(u, fmt::format("HMMI: covariance of component {}", k));
    const Eigen::MatrixXd p = whole.solve(Eigen::MatrixXd::Identity(joint.dim, joint.dim));
    const Eigen::MatrixXd pyy = 0.5 * (p.bottomRightCorner(kv, kv) + p.bottomRightCorner(kv, kv).transpose());
    const Eigen::MatrixXd pya = p.bottomLeftCorner(kv, d);
    const Eigen::MatrixXd inverse = kernels::cholesky(pyy, fmt::format("HMMI: visual precision of component {}", k))
                                        .solve(Eigen::MatrixXd::Identity(kv, kv));
    const Eigen::VectorXd weighted_mean = pyy * joint.means.col(k).tail(kv);  // P^yy_k μ^y_k
    const Eigen::VectorXd ya_mean = pya * joint.means.col(k).head(d);
    for (int i = 0; i < kv; ++i) {
      stacked_ya_.col(at(k, i)) = pya.row(i).transpose();
      ya_means_(at(k, i)) = ya_mean(i);
      observed_means_(at(k, i)) = joint.means(d + i, k);
      for (int j = 0; j < kv; ++j)
        inverse_yy_((Eigen::Index(k / kLanes) * kv * kv + Eigen::Index(i) * kv + j) * kLanes + k % kLanes) = 0.5 * (inverse(i, j) + inverse(j, i));
    }
    for (int i = 0, at = 0; i < kv; ++i)
      for (int j = i; j < kv; ++j, ++at) {
        e_weights(at, k) = (i == j ? -0.5 : -1.0) * pyy(i, j);
        m_weights(k, at) = pyy(i, j);
      }
    e_weights.col(k).tail(kv) = weighted_mean;
    m_weights.row(k).tail(kv) = weighted_mean.transpose();
    const double aa = log_det(kernels::cholesky(u.topLeftCorner(d, d), fmt::format("HMMI: audio covariance of component {}", k)));
    const double yy = log_det(kernels::cholesky(u.bottomRightCorner(kv, kv), fmt::format("HMMI: visual covariance of component {}", k)));
    base_constant_(k) = 0.5 * (aa + yy - log_det(whole)) - 0.5 * kv * std::log(2.0 * std::numbers::pi) - 0.5 * yy -
                        0.5 * joint.means.col(k).tail(kv).dot(weighted_mean);
  }
  const std::size_t weights = std::size_t(packed() + kv);
  e_packed_.resize(kernels::packed_size(weights, std::size_t(components_)));
  kernels::pack_panels(e_weights.data(), std::size_t(components_), weights, std::size_t(components_), e_packed_.data());
  m_packed_.resize(kernels::packed_size(std::size_t(components_), weights));
  kernels::pack_panels(m_weights.data(), weights, std::size_t(components_), weights, m_packed_.data());
}

RowMatrix JointPrecisions::cross(ConstRowMatrixRef audio) const {
  RowMatrix c(audio.rows(), stacked_ya_.cols());
  c.noalias() = audio * stacked_ya_;
  c.rowwise() -= ya_means_;
  return c;
}

JointPrecisions::Sentence JointPrecisions::sentence(ConstRowMatrixRef audio, RowMatrix marginal_log_joint, EmissionScratch& w) const {
  Sentence s;
  if (marginal_log_joint.rows() != audio.rows() || marginal_log_joint.cols() != components_) {
    marginal_log_joint.resize(audio.rows(), components_);
    audio_marginal_.log_joint(audio, marginal_log_joint, w);
  }
  s.cross = cross(audio);
  s.base = std::move(marginal_log_joint);
  with_observed_dim([&](auto n) {  // base += −½ cᵀ (P^yy)⁻¹ c + cᵀ μ^y + base_constant, frame by frame
    for (Eigen::Index t = 0; t < audio.rows(); ++t) add_constant_part(n, s.cross.row(t).data(), s.base.row(t).data());
  });
  return s;
}

void JointPrecisions::weighted_precisions(const RowMatrix& gamma, JointScratch& w) const {
  const Eigen::Index weights = packed() + observed_dim_;
  w.matrices.resize(gamma.rows(), weights);
  kernels::multiply_packed(gamma.data(), std::size_t(components_), std::size_t(gamma.rows()), std::size_t(components_), m_packed_.data(),
                           std::size_t(weights), w.matrices.data(), std::size_t(weights), false);
}

void JointPrecisions::add_quadratic_part(const RowMatrix& observed, RowMatrix& out, RowMatrix& features) const {
  const int kv = observed_dim_;
  features.resize(observed.rows(), packed() + kv);
  for (Eigen::Index t = 0; t < observed.rows(); ++t) {
    const double* y = observed.row(t).data();
    double* f = features.row(t).data();
    for (int i = 0; i < kv; ++i)
      for (int j = i; j < kv; ++j) *f++ = y[i] * y[j];
    for (int i = 0; i < kv; ++i) *f++ = y[i];
  }
  kernels::multiply_packed(features.data(), std::size_t(features.cols()), std::size_t(features.rows()), std::size_t(features.cols()),
                           e_packed_.data(), std::size_t(components_), out.data(), std::size_t(components_), true);
}

void JointPrecisions::log_joint(const Sentence& s, const RowMatrix& observed, RowMatrix& out, RowMatrix& features) const {
  out.resize(observed.rows(), components_);
  with_observed_dim([&](auto n) {
    for (Eigen::Index t = 0; t < observed.rows(); ++t)
      linear_part(n, s.cross.row(t).data(), s.base.row(t).data(), observed.row(t).data(), out.row(t).data());
  });
  add_quadratic_part(observed, out, features);
}

void JointPrecisions::log_joint(const Sentence& s, const RowMatrix& observed, RowMatrix& out) const {
  RowMatrix features;
  log_joint(s, observed, out, features);
}

double JointPrecisions::e_step(const Sentence& s, const RowMatrix& observed, RowMatrix& gamma, JointScratch& w, const Chain& markov,
                               bool linear_ready) const {
  if (linear_ready) add_quadratic_part(observed, gamma, w.features);
  else log_joint(s, observed, gamma, w.features);
  w.states.resize(observed.rows(), markov.states);
  ForwardBackwardResult r = forward_backward(markov, mixtures_, gamma, w.states, w.no_counts, w.forward_backward);
  if (r.underflow) {
    log_joint(s, observed, gamma, w.features);
    r = reference::forward_backward(markov, mixtures_, gamma, w.states, w.no_counts);
  }
  if (!std::isfinite(r.log_likelihood)) fail("synthesize: the joint model gives the sequence zero likelihood");
  return r.log_likelihood;
}

}  // namespace avmap::hmm::detail
