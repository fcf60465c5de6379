#include "avmap/hmm/cross_modal.hpp"

#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/kernels/block_tridiagonal.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <tbb/blocked_range.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

namespace avmap::hmm {
namespace {


void check_audio(const CrossModalHmm& m, ConstRowMatrixRef audio, std::string_view who) {
  if (audio.rows() < 1) fail("{}: the audio sequence is empty", who);
  if (audio.cols() != m.audio_dim) fail("{}: audio has {} dimensions, the model expects {}", who, audio.cols(), m.audio_dim);
  if (!audio.allFinite()) fail("{}: the audio has a non-finite value", who);
}

// Component log-joints of `frames` and, with them, the Viterbi path.
struct Decoded {
  RowMatrix log_joint;
  ViterbiPath path;
};

Decoded decode_one(const Emissions& emissions, const Chain& chain, int mixtures, ConstRowMatrixRef frames) {
  Decoded d;
  Workspace w;
  d.log_joint.resize(frames.rows(), emissions.components());
  emissions.log_joint(frames, d.log_joint, w);
  d.path = viterbi(chain, mixtures, d.log_joint, w);
  return d;
}

// LMS-HMM's regressions: per component v̂ = offset_k + R_k a, R_k = U^va (U^aa)⁻¹, offset_k = μ^v − R_k μ^a.
struct LmsRegression {
  int mixtures = 1;
  std::vector<Eigen::MatrixXd> regression;
  Eigen::MatrixXd offsets;

  LmsRegression(const GmmHmm& joint, int d) : mixtures(joint.mixtures), offsets(joint.dim - d, joint.components()) {
    const int kv = joint.dim - d;
    regression.resize(std::size_t(joint.components()));
    for (int k = 0; k < joint.components(); ++k) {
      const Eigen::MatrixXd u = joint.covariance_of(k);
      const Eigen::LLT<Eigen::MatrixXd> aa = kernels::cholesky(u.topLeftCorner(d, d), fmt::format("LMS-HMM: audio covariance of component {}", k));
      regression[std::size_t(k)] = aa.solve(u.topRightCorner(d, kv)).transpose();
      offsets.col(k) = joint.means.col(k).tail(kv) - regression[std::size_t(k)] * joint.means.col(k).head(d);
    }
  }

  // E[v | a, q] from the audio log-joints of the state's components.
  RowMatrix conditional_mean(ConstRowMatrixRef audio, std::span<const int> states, const RowMatrix& audio_log_joint) const {
    const Eigen::Index kv = offsets.rows();
    const int m = mixtures;
    RowMatrix out(audio.rows(), kv);
    Eigen::VectorXd weights(m);
    for (Eigen::Index t = 0; t < audio.rows(); ++t) {
      const int j = states[std::size_t(t)];
      const double top = audio_log_joint.row(t).segment(j * m, m).maxCoeff();
      for (int c = 0; c < m; ++c) weights(c) = std::exp(audio_log_joint(t, j * m + c) - top);
      weights /= weights.sum();
      Eigen::VectorXd v = Eigen::VectorXd::Zero(kv);
      for (int c = 0; c < m; ++c) {
        const int k = j * m + c;
        v += weights(c) * (offsets.col(k) + regression[std::size_t(k)] * audio.row(t).transpose());
      }
      out.row(t) = v.transpose();
    }
    return out;
  }
};

// HMMI's joint model in the form its EM over v̂ uses. With y = v − μ^v_k, x = a − μ^a_k, the joint
// precision P_k = U_k⁻¹ and c = P^va_k x,
//   log N([a; v]; μ_k, U_k) = log N(a; μ^a_k, U^aa_k) + ½ log(|U^aa_k| |U^vv_k| / |U_k|) − ½ cᵀ (P^vv_k)⁻¹ c
//                             − ½ kv log 2π − ½ log|U^vv_k| − cᵀ y − ½ yᵀ P^vv_k y
// (P^aa = (U^aa)⁻¹ + P^av (P^vv)⁻¹ P^va and |U| = |U^vv| |U^aa − U^av (U^vv)⁻¹ U^va|). The first term is
// the audio marginal's density, which LMS-HMM's Viterbi pass has already computed; everything but the
// last two terms is computed once per sentence, so an EM iteration costs T·K·kv², not T·K·(D + kv)².
struct HmmiCache {
  int audio_dim = 0, visual_dim = 0, components = 0, mixtures = 1;
  // The products of an iteration, over the kv(kv+1)/2 distinct entries of the symmetric P^vv_k (packed: i ≤ j):
  Eigen::MatrixXd e_weights;     // (packed + kv) × K: −½ P^vv_ii, −P^vv_ij (i < j); P^vv_k μ^v_k
  RowMatrix m_weights;           // K × (packed + kv): P^vv_ij (i ≤ j); P^vv_k μ^v_k + P^va_k μ^a_k
  Eigen::MatrixXd stacked_va;    // D × (K·kv): block k = (P^va_k)ᵀ
  Eigen::RowVectorXd va_means;   // K·kv: block k = (P^va_k μ^a_k)ᵀ
  Eigen::MatrixXd visual_means;  // kv × K
  // K: ½ log(|U^aa_k| |U^vv_k| / |U_k|) − ½ kv log 2π − ½ log|U^vv_k| − ½ μ^v_kᵀ P^vv_k μ^v_k (sentence's base)
  Eigen::RowVectorXd base_constant;
  RowMatrix inverse_vv;          // K × kv²: (P^vv_k)⁻¹ (row-major)
  Emissions audio_marginal;      // log c_k + log N(a; μ^a_k, U^aa_k)
  Chain chain;

  HmmiCache(const GmmHmm& joint, int d)
      : audio_dim(d), visual_dim(joint.dim - d), components(joint.components()), mixtures(joint.mixtures),
        audio_marginal(marginal(joint, 0, d), DensityForm::automatic, "HMMI: audio model"), chain(make_chain(joint)) {
    const int kv = visual_dim;
    inverse_vv.resize(components, kv * kv);
    stacked_va.resize(d, Eigen::Index(components) * kv);
    va_means.resize(Eigen::Index(components) * kv);
    visual_means = joint.means.bottomRows(kv);
    base_constant.resize(components);
    e_weights.resize(packed() + kv, components);
    m_weights.resize(components, packed() + kv);
    const auto log_det = [](const Eigen::LLT<Eigen::MatrixXd>& llt) { return 2.0 * llt.matrixLLT().diagonal().array().log().sum(); };
    for (int k = 0; k < components; ++k) {
      const Eigen::MatrixXd u = joint.covariance_of(k);
      const Eigen::LLT<Eigen::MatrixXd> whole = kernels::cholesky(u, fmt::format("HMMI: covariance of component {}", k));
      const Eigen::MatrixXd p = whole.solve(Eigen::MatrixXd::Identity(joint.dim, joint.dim));
      const Eigen::MatrixXd pvv = 0.5 * (p.bottomRightCorner(kv, kv) + p.bottomRightCorner(kv, kv).transpose());
      const Eigen::MatrixXd pva = p.bottomLeftCorner(kv, d);
      const Eigen::MatrixXd inverse = kernels::cholesky(pvv, fmt::format("HMMI: visual precision of component {}", k))
                                          .solve(Eigen::MatrixXd::Identity(kv, kv));
      const RowMatrix inverse_rows = 0.5 * (inverse + inverse.transpose());
      inverse_vv.row(k) = Eigen::Map<const Eigen::RowVectorXd>(inverse_rows.data(), kv * kv);
      const Eigen::VectorXd weighted_visual_mean = pvv * joint.means.col(k).tail(kv);  // P^vv_k μ^v_k
      stacked_va.middleCols(Eigen::Index(k) * kv, kv) = pva.transpose();
      va_means.segment(Eigen::Index(k) * kv, kv) = (pva * joint.means.col(k).head(d)).transpose();
      for (int i = 0, at = 0; i < kv; ++i)
        for (int j = i; j < kv; ++j, ++at) {
          e_weights(at, k) = (i == j ? -0.5 : -1.0) * pvv(i, j);
          m_weights(k, at) = pvv(i, j);
        }
      e_weights.col(k).tail(kv) = weighted_visual_mean;
      m_weights.row(k).tail(kv) = (weighted_visual_mean + pva * joint.means.col(k).head(d)).transpose();
      const double aa = log_det(kernels::cholesky(u.topLeftCorner(d, d), fmt::format("HMMI: audio covariance of component {}", k)));
      const double vv = log_det(kernels::cholesky(u.bottomRightCorner(kv, kv), fmt::format("HMMI: visual covariance of component {}", k)));
      base_constant(k) = 0.5 * (aa + vv - log_det(whole)) - 0.5 * kv * std::log(2.0 * std::numbers::pi) - 0.5 * vv -
                         0.5 * joint.means.col(k).tail(kv).dot(weighted_visual_mean);
    }
  }

  // The parts of one sentence's log-joints that do not change with v̂ (T×K): expanding
  // yᵀ P^vv y = vᵀP^vv v − 2 vᵀP^vv μ^v + μ^vᵀP^vv μ^v and cᵀ y = cᵀ v − cᵀ μ^v,
  //   base = [audio marginal's log-joint] + base_constant_k − ½ cᵀ (P^vv_k)⁻¹ c + cᵀ μ^v_k;
  // `cross` = c = P^va_k (a_t − μ^a_k) (T × K·kv) and `projected` = P^va_k a_t (the M-step's).
  // `projected` and `cross` are column-major, so that the per-component sums of an iteration run along
  // the frames.
  struct Sentence {
    RowMatrix base;
    Eigen::MatrixXd projected, cross;
  };
  // `marginal_log_joint`: log c_k + log N(a_t; μ^a_k, U^aa_k) where the caller has it (LMS-HMM's pass), else empty.
  Sentence sentence(ConstRowMatrixRef audio, RowMatrix marginal_log_joint, Workspace& w) const {
    const int kv = visual_dim;
    Sentence s;
    if (marginal_log_joint.rows() != audio.rows() || marginal_log_joint.cols() != components) {
      marginal_log_joint.resize(audio.rows(), components);
      audio_marginal.log_joint(audio, marginal_log_joint, w);
    }
    s.projected.noalias() = audio * stacked_va;
    s.cross = s.projected.rowwise() - va_means;
    Eigen::MatrixXd extra(audio.rows(), components);  // −½ cᵀ (P^vv)⁻¹ c + cᵀ μ^v + base_constant
    for (int k = 0; k < components; ++k) {
      const auto c = s.cross.middleCols(Eigen::Index(k) * kv, kv);
      const Eigen::Map<const RowMatrix> inverse(inverse_vv.row(k).data(), kv, kv);
      extra.col(k) = (-0.5 * (c * inverse).cwiseProduct(c).rowwise().sum() + c * visual_means.col(k)).array() + base_constant(k);
    }
    s.base = std::move(marginal_log_joint);
    s.base += extra;
    return s;
  }

  int packed() const noexcept { return visual_dim * (visual_dim + 1) / 2; }

  // log_joint(t, k) = log c_k + log N([a_t; v̂_t]; μ_k, U_k)
  //   = base − (P^va_k x_t)ᵀ v̂_t + [v̂_i v̂_j (i ≤ j), v̂] · e_weights_k: one T × (packed + kv) × K product.
  void log_joint(const Sentence& s, const RowMatrix& visual, RowMatrix& out) const {
    const int kv = visual_dim;
    const Eigen::Index t_count = visual.rows();
    RowMatrix features(t_count, packed() + kv);
    for (Eigen::Index t = 0; t < t_count; ++t) {
      const double* v = visual.row(t).data();
      double* f = features.row(t).data();
      for (int i = 0; i < kv; ++i)
        for (int j = i; j < kv; ++j) *f++ = v[i] * v[j];
      for (int i = 0; i < kv; ++i) *f++ = v[i];
    }
    Eigen::MatrixXd cross_term(t_count, components);  // Σ_i c_i(t, k) v̂_i(t), along the frames
    const Eigen::MatrixXd v = visual;
    for (int k = 0; k < components; ++k) {
      auto column = cross_term.col(k);
      column = s.cross.col(Eigen::Index(k) * kv).cwiseProduct(v.col(0));
      for (int i = 1; i < kv; ++i) column += s.cross.col(Eigen::Index(k) * kv + i).cwiseProduct(v.col(i));
    }
    out = s.base;
    out.noalias() += features * e_weights;
    out -= cross_term;
  }

  // Buffers of one refine, kept across its iterations.
  struct Scratch {
    Workspace workspace;
    RowMatrix states, matrices;
    Eigen::MatrixXd counts;
    Eigen::LLT<Eigen::MatrixXd> llt;
  };

  // E-step: component posteriors γ (T×K) of [a; v̂] and log p(a, v̂ | λ).
  double e_step(const Sentence& s, const RowMatrix& visual, RowMatrix& gamma, Scratch& w) const {
    log_joint(s, visual, gamma);
    w.states.resize(visual.rows(), chain.states);
    w.counts.setZero(chain.states, chain.states);  // transition counts: not used here
    ForwardBackwardResult r = forward_backward(chain, mixtures, gamma, w.states, w.counts, w.workspace);
    if (r.underflow) {
      log_joint(s, visual, gamma);
      r = reference::forward_backward(chain, mixtures, gamma, w.states, w.counts);
    }
    if (!std::isfinite(r.log_likelihood)) fail("synthesize: the joint model gives the sequence zero likelihood");
    return r.log_likelihood;
  }

  // v̂_t = (Σ_k γ P^vv_k)⁻¹ Σ_k γ (c_k − P^va_k a_t); `projected` = a · stacked_va.
  RowMatrix m_step(const RowMatrix& gamma, const Eigen::MatrixXd& projected, Scratch& w) const {
    const int kv = visual_dim;
    const Eigen::Index t_count = gamma.rows();
    w.matrices.noalias() = gamma * m_weights;  // T × (packed + kv): Σ_k γ P^vv_k (packed), Σ_k γ c_k
    // b_t = Σ_k γ c_k − Σ_k γ P^va_k a_t, the second along the frames.
    const Eigen::MatrixXd g = gamma;
    Eigen::MatrixXd b = w.matrices.rightCols(kv);
    for (int k = 0; k < components; ++k)
      for (int i = 0; i < kv; ++i) b.col(i) -= g.col(k).cwiseProduct(projected.col(Eigen::Index(k) * kv + i));
    RowMatrix out(t_count, kv);
    Eigen::MatrixXd m(kv, kv);
    for (Eigen::Index t = 0; t < t_count; ++t) {
      const double* sums = w.matrices.row(t).data();
      for (int i = 0; i < kv; ++i)
        for (int j = i; j < kv; ++j) m(i, j) = m(j, i) = *sums++;
      w.llt.compute(m);
      if (w.llt.info() != Eigen::Success) fail("HMMI M-step: the visual precision of frame {} is not positive definite", t);
      out.row(t) = w.llt.solve(b.row(t).transpose()).transpose();
    }
    return out;
  }

  // EM over v̂ from `start` (hmmi_refine); `marginal_log_joint` as for sentence().
  HmmiResult refine(ConstRowMatrixRef audio, RowMatrix start, const HmmiOptions& options, RowMatrix marginal_log_joint = {}) const {
    if (start.rows() != audio.rows() || start.cols() != visual_dim)
      fail("hmmi_refine: start is {}×{}, expected {}×{}", start.rows(), start.cols(), audio.rows(), visual_dim);
    if (audio.cols() != audio_dim) fail("hmmi_refine: audio has {} dimensions, expected {}", audio.cols(), audio_dim);
    Scratch w;
    const Sentence s = sentence(audio, std::move(marginal_log_joint), w.workspace);
    HmmiResult result;
    result.visual = std::move(start);
    RowMatrix gamma;
    double previous = e_step(s, result.visual, gamma, w);
    result.log_likelihoods.push_back(previous);
    for (int it = 1; it <= options.max_iterations; ++it) {
      RowMatrix next = m_step(gamma, s.projected, w);
      RowMatrix next_gamma;
      const double current = e_step(s, next, next_gamma, w);
      result.visual = std::move(next);
      gamma = std::move(next_gamma);
      result.log_likelihoods.push_back(current);
      result.iterations = it;
      // A decrease is never convergence (EM must not lower log p(a, v̂ | λ)); it is counted.
      const double change = (current - previous) / std::abs(previous);
      if (change < -kLikelihoodSlack) ++result.decreases;
      else if (change <= options.tolerance) {
        result.converged = true;
        break;
      }
      previous = current;
    }
    return result;
  }
};

// R-HMM's observations: [v_t, Δv_t] of every sequence.
SequenceSet delta_observations(const SequenceSet& visual);

}  // namespace

std::string_view to_string(MappingMethod method) noexcept {
  switch (method) {
    case MappingMethod::rhmm: return "rhmm";
    case MappingMethod::lms: return "lms";
    case MappingMethod::hmmi: return "hmmi";
  }
  return "hmmi";
}

MappingMethod parse_mapping_method(std::string_view text, std::string_view who) {
  if (text == "rhmm" || text == "r-hmm") return MappingMethod::rhmm;
  if (text == "lms" || text == "lms-hmm") return MappingMethod::lms;
  if (text == "hmmi") return MappingMethod::hmmi;
  fail("{}: unknown method '{}' (expected rhmm, lms or hmmi)", who, text);
}

void check_pairs(const SequenceSet& audio, const SequenceSet& visual, std::string_view who) {
  if (audio.size() != visual.size())
    fail("{}: {} audio sequences but {} visual ones", who, audio.size(), visual.size());
  for (Eigen::Index s = 0; s < audio.size(); ++s)
    if (audio.length(s) != visual.length(s))
      fail("{}: sequence {}: audio has {} frames, video {}", who, s, audio.length(s), visual.length(s));
}

RowMatrix with_deltas(ConstRowMatrixRef visual) {
  const Eigen::Index k = visual.cols();
  RowMatrix out(visual.rows(), 2 * k);
  out.leftCols(k) = visual;
  out.row(0).tail(k).setZero();
  for (Eigen::Index t = 1; t < visual.rows(); ++t) out.row(t).tail(k) = visual.row(t) - visual.row(t - 1);
  return out;
}

namespace {
SequenceSet delta_observations(const SequenceSet& visual) {
  RowMatrix observations(visual.total_frames(), 2 * visual.dim());
  for (Eigen::Index s = 0; s < visual.size(); ++s)
    observations.middleRows(visual.offset(s), visual.length(s)) = with_deltas(visual.sequence(s));
  return SequenceSet(std::move(observations), visual.lengths(), "train_mapper");
}
}  // namespace

GmmHmm marginal(const GmmHmm& model, int first, int count) {
  if (first < 0 || count < 1 || first + count > model.dim)
    fail("marginal: dimensions [{}, {}) outside a model of dimension {}", first, first + count, model.dim);
  GmmHmm m = model;
  m.dim = count;
  m.means = model.means.middleRows(first, count);
  if (model.covariance == CovarianceType::full)
    for (std::size_t k = 0; k < m.covariances.size(); ++k)
      m.covariances[k] = model.covariances[k].block(first, first, count, count);
  else
    m.variances = model.variances.middleRows(first, count);
  return m;
}

GmmHmm remap(const GmmHmm& visual_model, const SequenceSet& visual_observations, const SequenceSet& audio,
             const TrainingOptions& options) {
  check_pairs(audio, visual_observations, "remap");
  const Posteriors post = posteriors(visual_model, visual_observations, options.threads, options.density);
  const ComponentStatistics stats =
      component_statistics(audio, post.components, visual_model.covariance, options.posterior_threshold, options.threads);
  GmmHmm out = make_model(visual_model.states, visual_model.mixtures, int(audio.dim()), visual_model.covariance,
                          visual_model.topology);
  out.log_initial = visual_model.log_initial;
  out.log_transition = visual_model.log_transition;
  out.log_weights = visual_model.log_weights;
  const Eigen::VectorXd variance = global_variance(audio);
  const Eigen::VectorXd mean = audio.frames().colwise().mean().transpose();
  for (int k = 0; k < out.components(); ++k) {
    const bool empty = stats.occupancy(k) < options.min_occupancy;
    out.means.col(k) = empty ? mean : Eigen::VectorXd(stats.means.col(k));
    if (out.covariance == CovarianceType::full) {
      Eigen::MatrixXd u = empty ? Eigen::MatrixXd(variance.asDiagonal()) : stats.covariances[std::size_t(k)];
      kernels::regularize_covariance(u, variance, options.regularization);
      kernels::factor_covariance(u);
      out.covariances[std::size_t(k)] = u;
    } else {
      Eigen::VectorXd v = empty ? variance : Eigen::VectorXd(stats.variances.col(k));
      kernels::regularize_variances(v, variance, options.regularization);
      kernels::repair_variances(v);
      out.variances.col(k) = v;
    }
  }
  return out;
}

RowMatrix smooth_trajectory(const GmmHmm& model, std::span<const int> components) {
  if (model.dim % 2 != 0) fail("smooth_trajectory: the model has odd dimension {}, expected [v, Δv]", model.dim);
  const int kv = model.dim / 2;
  const Eigen::Index t_count = Eigen::Index(components.size());
  if (t_count == 0) fail("smooth_trajectory: no frames");
  // Precision P_k and P_k μ_k of each component, computed when first used.
  std::vector<Eigen::MatrixXd> precision(std::size_t(model.components()));
  std::vector<Eigen::VectorXd> weighted_mean(std::size_t(model.components()));
  auto blocks = [&](int k) {
    if (k < 0 || k >= model.components()) fail("smooth_trajectory: component {} out of range", k);
    if (precision[std::size_t(k)].size() == 0) {
      precision[std::size_t(k)] = kernels::cholesky(model.covariance_of(k), fmt::format("smooth_trajectory: covariance of component {}", k))
                                      .solve(Eigen::MatrixXd::Identity(model.dim, model.dim));
      weighted_mean[std::size_t(k)] = precision[std::size_t(k)] * model.means.col(k);
    }
  };
  // o_t = E v_t + F v_{t−1}, E = [I; I], F = [0; −I] (t ≥ 1); o_0 = [I; 0] v_0.
  // With P = [A B; Bᵀ C] and Pμ = [g_p; g_d]:
  //   EᵀPE = A + B + Bᵀ + C, FᵀPF = C, EᵀPF = −(B + C), E₀ᵀPE₀ = A,
  //   EᵀPμ = g_p + g_d, FᵀPμ = −g_d, E₀ᵀPμ = g_p.
  RowMatrix diagonal = RowMatrix::Zero(t_count * kv, kv);
  RowMatrix sub = RowMatrix::Zero(std::max<Eigen::Index>(t_count - 1, 0) * kv, kv);
  RowMatrix rhs = RowMatrix::Zero(t_count, kv);
  for (Eigen::Index t = 0; t < t_count; ++t) {
    const int k = components[std::size_t(t)];
    blocks(k);
    const Eigen::MatrixXd& p = precision[std::size_t(k)];
    const auto a = p.topLeftCorner(kv, kv);
    const auto b = p.topRightCorner(kv, kv);
    const auto c = p.bottomRightCorner(kv, kv);
    const auto gp = weighted_mean[std::size_t(k)].head(kv);
    const auto gd = weighted_mean[std::size_t(k)].tail(kv);
    if (t == 0) {
      diagonal.middleRows(0, kv) += a;
      rhs.row(0) += gp.transpose();
      continue;
    }
    diagonal.middleRows(t * kv, kv) += a + b + b.transpose() + c;
    diagonal.middleRows((t - 1) * kv, kv) += c;
    sub.middleRows((t - 1) * kv, kv) = -(b + c);
    rhs.row(t) += (gp + gd).transpose();
    rhs.row(t - 1) -= gd.transpose();
  }
  if (!kernels::solve_block_tridiagonal(diagonal, sub, rhs))
    fail("smooth_trajectory: the trajectory system is not positive definite");
  return rhs;
}

RowMatrix conditional_mean(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, std::span<const int> states) {
  if (audio_dim < 1 || audio_dim >= joint.dim) fail("conditional_mean: audio dimension {} for a joint model of {}", audio_dim, joint.dim);
  if (audio.cols() != audio_dim) fail("conditional_mean: audio has {} dimensions, expected {}", audio.cols(), audio_dim);
  if (Eigen::Index(states.size()) != audio.rows()) fail("conditional_mean: {} states for {} frames", states.size(), audio.rows());
  const GmmHmm audio_model = marginal(joint, 0, audio_dim);
  RowMatrix log_joint(audio.rows(), audio_model.components());
  Workspace w;
  Emissions(audio_model).log_joint(audio, log_joint, w);
  return LmsRegression(joint, audio_dim).conditional_mean(audio, states, log_joint);
}

RowMatrix hmmi_m_step(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, const RowMatrix& posteriors) {
  const HmmiCache cache(joint, audio_dim);
  HmmiCache::Scratch w;
  return cache.m_step(posteriors, audio * cache.stacked_va, w);
}

HmmiResult hmmi_refine(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, RowMatrix start,
                       const HmmiOptions& options) {
  if (audio_dim < 1 || audio_dim >= joint.dim) fail("hmmi_refine: audio dimension {} for a joint model of {}", audio_dim, joint.dim);
  return HmmiCache(joint, audio_dim).refine(audio, std::move(start), options);
}

// What synthesis needs of a mapper's HMMs: the audio model's densities and
// chain (R-HMM's remapped model, or the joint's marginal), and for a joint
// model LMS-HMM's regressions and HMMI's form of the joint (so that a prepared
// LMS-HMM mapper also serves as HMMI, which shares its model).
struct SynthesisCache {
  std::optional<Emissions> audio;
  Chain audio_chain;
  int audio_mixtures = 1;
  std::optional<LmsRegression> lms;
  std::optional<HmmiCache> hmmi;

  explicit SynthesisCache(const CrossModalHmm& m) {
    if (m.audio.dim == m.audio_dim && m.audio.states > 0) {
      audio.emplace(m.audio, DensityForm::automatic, "synthesize: audio model");
      audio_chain = make_chain(m.audio);
      audio_mixtures = m.audio.mixtures;
    }
    if (m.joint.dim == m.audio_dim + m.visual_dim && m.joint.states > 0 && m.audio_dim > 0 && m.visual_dim > 0) {
      lms.emplace(m.joint, m.audio_dim);
      hmmi.emplace(m.joint, m.audio_dim);
    }
  }
  bool serves(MappingMethod method) const { return audio && (method == MappingMethod::rhmm || (lms && hmmi)); }
};

void validate(const CrossModalHmm& m, std::string_view who) {
  if (m.audio_dim < 1 || m.visual_dim < 1) fail("{}: mapper dimensions audio {}, visual {}", who, m.audio_dim, m.visual_dim);
  if (m.method == MappingMethod::rhmm) {
    validate(m.visual, who);
    validate(m.audio, who);
    if (m.visual.dim != 2 * m.visual_dim) fail("{}: R-HMM visual model has dimension {}, expected {}", who, m.visual.dim, 2 * m.visual_dim);
    if (m.audio.dim != m.audio_dim) fail("{}: R-HMM audio model has dimension {}, expected {}", who, m.audio.dim, m.audio_dim);
    if (m.audio.states != m.visual.states || m.audio.mixtures != m.visual.mixtures)
      fail("{}: R-HMM audio and visual models differ in shape", who);
  } else {
    validate(m.joint, who);
    if (m.joint.dim != m.audio_dim + m.visual_dim)
      fail("{}: joint model has dimension {}, expected {} + {}", who, m.joint.dim, m.audio_dim, m.visual_dim);
  }
  if (m.hmmi.max_iterations < 0 || !(m.hmmi.tolerance >= 0.0)) fail("{}: invalid HMMI options", who);
}

void CrossModalHmm::prepare() { synthesis_cache = std::make_shared<const SynthesisCache>(*this); }

std::shared_ptr<const SynthesisCache> CrossModalHmm::cache_for_synthesis() const {
  if (synthesis_cache && synthesis_cache->serves(method)) return synthesis_cache;
  return std::make_shared<const SynthesisCache>(*this);
}

RowMatrix CrossModalHmm::synthesize(ConstRowMatrixRef audio_frames, SynthesisReport* report) const {
  return synthesize(*cache_for_synthesis(), audio_frames, report);
}

RowMatrix CrossModalHmm::synthesize(const SynthesisCache& cache, ConstRowMatrixRef audio_frames, SynthesisReport* report) const {
  check_audio(*this, audio_frames, "synthesize");
  const Decoded d = decode_one(*cache.audio, cache.audio_chain, cache.audio_mixtures, audio_frames);
  if (method == MappingMethod::rhmm) {
    std::vector<int> components(d.path.states.size());
    for (std::size_t t = 0; t < components.size(); ++t)
      components[t] = d.path.states[t] * audio.mixtures + d.path.components[t];
    return smooth_trajectory(visual, components);
  }
  const std::vector<int> states(d.path.states.begin(), d.path.states.end());
  RowMatrix estimate = cache.lms->conditional_mean(audio_frames, states, d.log_joint);
  if (method == MappingMethod::lms) return estimate;
  // The audio model of LMS-HMM and HMMI is the joint's marginal: its log-joints are HMMI's audio part.
  HmmiResult refined = cache.hmmi->refine(audio_frames, std::move(estimate), hmmi, d.log_joint);
  if (report) {
    report->hmmi_iterations = refined.iterations;
    report->hmmi_converged = refined.converged;
    report->hmmi_decreases = refined.decreases;
    report->log_likelihoods = refined.log_likelihoods;
  }
  return std::move(refined.visual);
}

HmmiResult CrossModalHmm::fine_tune(ConstRowMatrixRef audio_frames, RowMatrix start) const {
  if (method == MappingMethod::rhmm) fail("fine_tune: an R-HMM mapper has no joint model");
  check_audio(*this, audio_frames, "fine_tune");
  return cache_for_synthesis()->hmmi->refine(audio_frames, std::move(start), hmmi);
}

std::vector<RowMatrix> CrossModalHmm::synthesize(const SequenceSet& audio_set, int threads,
                                                 std::vector<SynthesisReport>* reports) const {
  const std::shared_ptr<const SynthesisCache> cache = cache_for_synthesis();
  std::vector<RowMatrix> out(std::size_t(audio_set.size()));
  if (reports) reports->assign(std::size_t(audio_set.size()), SynthesisReport{});
  tbb::task_arena arena(threads > 0 ? threads : tbb::info::default_concurrency());
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, audio_set.size(), 1), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index s = r.begin(); s < r.end(); ++s)
        out[std::size_t(s)] = synthesize(*cache, audio_set.sequence(s), reports ? &(*reports)[std::size_t(s)] : nullptr);
    });
  });
  return out;
}

namespace {

// What every train_mapper fills before training: method, dimensions, HMMI options.
CrossModalHmm untrained_mapper(const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options) {
  CrossModalHmm m;
  m.method = options.method;
  m.audio_dim = int(audio.dim());
  m.visual_dim = int(visual.dim());
  m.hmmi = options.hmmi;
  return m;
}

// R-HMM's visual HMM on its [v, Δv] observations.
GmmHmm train_on_deltas(const SequenceSet& visual_observations, const MapperOptions& options, const IterationCallback& on_iteration,
                       TrainingReport* report) {
  GmmHmm model = initialize_model(visual_observations, options.states, options.mixtures, options.covariance, options.topology,
                                  options.initialization);
  TrainingReport run = train(model, visual_observations, options.training, on_iteration);
  if (report) *report = std::move(run);
  return model;
}

// An R-HMM mapper from its visual HMM: the remapping (eq. 2) and the synthesis cache.
CrossModalHmm remapped_mapper(const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options, GmmHmm visual_model,
                              const SequenceSet& visual_observations) {
  CrossModalHmm m = untrained_mapper(audio, visual, options);
  m.visual = std::move(visual_model);
  m.audio = remap(m.visual, visual_observations, audio, options.training);
  m.prepare();
  return m;
}

}  // namespace

GmmHmm train_visual_model(const SequenceSet& visual, const MapperOptions& options, const IterationCallback& on_iteration,
                          TrainingReport* report) {
  return train_on_deltas(delta_observations(visual), options, on_iteration, report);
}

CrossModalHmm train_mapper(const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options, GmmHmm visual_model) {
  check_pairs(audio, visual, "train_mapper");
  if (options.method != MappingMethod::rhmm) fail("train_mapper: a trained visual HMM is for R-HMM, not {}", to_string(options.method));
  if (visual_model.dim != 2 * visual.dim() || visual_model.states != options.states || visual_model.mixtures != options.mixtures)
    fail("train_mapper: the visual HMM ({} states × {} mixtures, dimension {}) does not fit these options and data ({} × {}, {})",
         visual_model.states, visual_model.mixtures, visual_model.dim, options.states, options.mixtures, 2 * visual.dim());
  return remapped_mapper(audio, visual, options, std::move(visual_model), delta_observations(visual));
}

CrossModalHmm train_mapper(const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options,
                           const IterationCallback& on_iteration, TrainingReport* report) {
  check_pairs(audio, visual, "train_mapper");
  if (options.method == MappingMethod::rhmm) {
    const SequenceSet visual_observations = delta_observations(visual);
    return remapped_mapper(audio, visual, options, train_on_deltas(visual_observations, options, on_iteration, report),
                           visual_observations);
  }
  CrossModalHmm m = untrained_mapper(audio, visual, options);
  RowMatrix frames(audio.total_frames(), audio.dim() + visual.dim());
  frames << audio.frames(), visual.frames();
  const SequenceSet joint_set(std::move(frames), audio.lengths(), "train_mapper");
  m.joint = initialize_model(joint_set, options.states, options.mixtures, options.covariance, options.topology, options.initialization);
  TrainingReport run = train(m.joint, joint_set, options.training, on_iteration);
  if (report) *report = std::move(run);
  m.audio = marginal(m.joint, 0, m.audio_dim);
  m.prepare();
  return m;
}

}  // namespace avmap::hmm
