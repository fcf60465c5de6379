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

namespace avmap::hmm {
namespace {


void check_audio(const CrossModalHmm& m, ConstRowMatrixRef audio, std::string_view who) {
  if (audio.rows() < 1) fail("{}: the audio sequence is empty", who);
  if (audio.cols() != m.audio_dim) fail("{}: audio has {} dimensions, the model expects {}", who, audio.cols(), m.audio_dim);
  if (!audio.allFinite()) fail("{}: the audio has a non-finite value", who);
}

// Component log-joints of `frames` under `model` and, with them, the Viterbi path.
struct Decoded {
  RowMatrix log_joint;
  ViterbiPath path;
};

Decoded decode_one(const GmmHmm& model, ConstRowMatrixRef frames) {
  Decoded d;
  Workspace w;
  const Emissions emissions(model);
  d.log_joint.resize(frames.rows(), model.components());
  emissions.log_joint(frames, d.log_joint, w);
  d.path = viterbi(make_chain(model), model.mixtures, d.log_joint, w);
  return d;
}

// E[v | a, q] from the audio log-joints of the state's components.
RowMatrix conditional_mean_from(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio,
                                std::span<const int> states, const RowMatrix& audio_log_joint) {
  const int d = audio_dim;
  const int kv = joint.dim - audio_dim;
  const int m = joint.mixtures;
  const int k_count = joint.components();
  // Per component: v̂ = offset_k + R_k a, R_k = U^va (U^aa)⁻¹, offset_k = μ^v − R_k μ^a.
  std::vector<Eigen::MatrixXd> regression(static_cast<std::size_t>(k_count));
  Eigen::MatrixXd offsets(kv, k_count);
  for (int k = 0; k < k_count; ++k) {
    const Eigen::MatrixXd u = joint.covariance_of(k);
    const Eigen::LLT<Eigen::MatrixXd> aa = kernels::cholesky(u.topLeftCorner(d, d), fmt::format("LMS-HMM: audio covariance of component {}", k));
    regression[std::size_t(k)] = aa.solve(u.topRightCorner(d, kv)).transpose();
    offsets.col(k) = joint.means.col(k).tail(kv) - regression[std::size_t(k)] * joint.means.col(k).head(d);
  }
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

// Precomputed precision blocks of the joint components for HMMI.
struct HmmiCache {
  int audio_dim = 0, visual_dim = 0, components = 0;
  RowMatrix precision_vv;      // K × kv², row k = vec(P^vv_k) (row-major)
  Eigen::MatrixXd constant;    // kv × K: P^vv_k μ^v_k + P^va_k μ^a_k
  Eigen::MatrixXd stacked_va;  // D × (K·kv): block k = (P^va_k)ᵀ

  HmmiCache(const GmmHmm& joint, int d) : audio_dim(d), visual_dim(joint.dim - d), components(joint.components()) {
    const int kv = visual_dim;
    precision_vv.resize(components, kv * kv);
    constant.resize(kv, components);
    stacked_va.resize(d, Eigen::Index(components) * kv);
    for (int k = 0; k < components; ++k) {
      const Eigen::MatrixXd u = joint.covariance_of(k);
      const Eigen::MatrixXd p =
          kernels::cholesky(u, fmt::format("HMMI: covariance of component {}", k)).solve(Eigen::MatrixXd::Identity(joint.dim, joint.dim));
      const Eigen::MatrixXd pvv = 0.5 * (p.bottomRightCorner(kv, kv) + p.bottomRightCorner(kv, kv).transpose());
      const Eigen::MatrixXd pva = p.bottomLeftCorner(kv, d);
      const RowMatrix pvv_rows = pvv;
      precision_vv.row(k) = Eigen::Map<const Eigen::RowVectorXd>(pvv_rows.data(), kv * kv);
      constant.col(k) = pvv * joint.means.col(k).tail(kv) + pva * joint.means.col(k).head(d);
      stacked_va.middleCols(Eigen::Index(k) * kv, kv) = pva.transpose();
    }
  }

  // v̂_t = (Σ_k γ P^vv_k)⁻¹ Σ_k γ (c_k − P^va_k a_t); `projected` = a · stacked_va.
  RowMatrix m_step(const RowMatrix& gamma, const RowMatrix& projected) const {
    const int kv = visual_dim;
    const Eigen::Index t_count = gamma.rows();
    const RowMatrix matrices = gamma * precision_vv;   // T × kv²
    const RowMatrix constants = gamma * constant.transpose();  // T × kv
    RowMatrix out(t_count, kv);
    for (Eigen::Index t = 0; t < t_count; ++t) {
      Eigen::VectorXd b = constants.row(t).transpose();
      for (int k = 0; k < components; ++k)
        b -= gamma(t, k) * projected.row(t).segment(Eigen::Index(k) * kv, kv).transpose();
      const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> m(
          matrices.row(t).data(), kv, kv);
      const auto llt = kernels::try_cholesky(m);
      if (!llt) fail("HMMI M-step: the visual precision of frame {} is not positive definite", t);
      out.row(t) = llt->solve(b).transpose();
    }
    return out;
  }
};

// E-step of HMMI: component posteriors of [a; v̂] and log p(a, v̂ | λ).
double hmmi_e_step(const Emissions& emissions, const Chain& chain, int mixtures, ConstRowMatrixRef audio,
                   const RowMatrix& visual, RowMatrix& gamma, Workspace& w) {
  RowMatrix joint_frames(audio.rows(), audio.cols() + visual.cols());
  joint_frames << audio, visual;
  gamma.resize(audio.rows(), emissions.components());
  emissions.log_joint(joint_frames, gamma, w);
  RowMatrix states(audio.rows(), chain.states);
  Eigen::MatrixXd counts = Eigen::MatrixXd::Zero(chain.states, chain.states);
  ForwardBackwardResult r = forward_backward(chain, mixtures, gamma, states, counts, w);
  if (r.underflow) {
    emissions.log_joint(joint_frames, gamma, w);
    r = reference::forward_backward(chain, mixtures, gamma, states, counts);
  }
  if (!std::isfinite(r.log_likelihood)) fail("synthesize: the joint model gives the sequence zero likelihood");
  return r.log_likelihood;
}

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
  return conditional_mean_from(joint, audio_dim, audio, states, log_joint);
}

RowMatrix hmmi_m_step(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, const RowMatrix& posteriors) {
  const HmmiCache cache(joint, audio_dim);
  return cache.m_step(posteriors, audio * cache.stacked_va);
}

HmmiResult hmmi_refine(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, RowMatrix start,
                       const HmmiOptions& options) {
  if (start.rows() != audio.rows() || start.cols() != joint.dim - audio_dim)
    fail("hmmi_refine: start is {}×{}, expected {}×{}", start.rows(), start.cols(), audio.rows(), joint.dim - audio_dim);
  const HmmiCache cache(joint, audio_dim);
  const RowMatrix projected = audio * cache.stacked_va;
  const Emissions emissions(joint);
  const Chain chain = make_chain(joint);
  Workspace w;
  HmmiResult result;
  result.visual = std::move(start);
  RowMatrix gamma;
  double previous = hmmi_e_step(emissions, chain, joint.mixtures, audio, result.visual, gamma, w);
  result.log_likelihoods.push_back(previous);
  for (int it = 1; it <= options.max_iterations; ++it) {
    RowMatrix next = cache.m_step(gamma, projected);
    RowMatrix next_gamma;
    const double current = hmmi_e_step(emissions, chain, joint.mixtures, audio, next, next_gamma, w);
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

RowMatrix CrossModalHmm::synthesize(ConstRowMatrixRef audio_frames, SynthesisReport* report) const {
  check_audio(*this, audio_frames, "synthesize");
  if (method == MappingMethod::rhmm) {
    const Decoded d = decode_one(audio, audio_frames);
    std::vector<int> components(d.path.states.size());
    for (std::size_t t = 0; t < components.size(); ++t)
      components[t] = d.path.states[t] * audio.mixtures + d.path.components[t];
    return smooth_trajectory(visual, components);
  }
  const Decoded d = decode_one(audio, audio_frames);
  const std::vector<int> states(d.path.states.begin(), d.path.states.end());
  RowMatrix estimate = conditional_mean_from(joint, audio_dim, audio_frames, states, d.log_joint);
  if (method == MappingMethod::lms) return estimate;
  HmmiResult refined = hmmi_refine(joint, audio_dim, audio_frames, std::move(estimate), hmmi);
  if (report) {
    report->hmmi_iterations = refined.iterations;
    report->hmmi_converged = refined.converged;
    report->hmmi_decreases = refined.decreases;
    report->log_likelihoods = refined.log_likelihoods;
  }
  return std::move(refined.visual);
}

std::vector<RowMatrix> CrossModalHmm::synthesize(const SequenceSet& audio_set, int threads,
                                                 std::vector<SynthesisReport>* reports) const {
  std::vector<RowMatrix> out(std::size_t(audio_set.size()));
  if (reports) reports->assign(std::size_t(audio_set.size()), SynthesisReport{});
  tbb::task_arena arena(threads > 0 ? threads : tbb::info::default_concurrency());
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, audio_set.size(), 1), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index s = r.begin(); s < r.end(); ++s)
        out[std::size_t(s)] = synthesize(audio_set.sequence(s), reports ? &(*reports)[std::size_t(s)] : nullptr);
    });
  });
  return out;
}

CrossModalHmm train_mapper(const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options,
                           const IterationCallback& on_iteration, TrainingReport* report) {
  check_pairs(audio, visual, "train_mapper");
  CrossModalHmm m;
  m.method = options.method;
  m.audio_dim = int(audio.dim());
  m.visual_dim = int(visual.dim());
  m.hmmi = options.hmmi;
  TrainingReport local;
  TrainingReport& run = report ? *report : local;
  if (options.method == MappingMethod::rhmm) {
    RowMatrix observations(visual.total_frames(), 2 * visual.dim());
    for (Eigen::Index s = 0; s < visual.size(); ++s)
      observations.middleRows(visual.offset(s), visual.length(s)) = with_deltas(visual.sequence(s));
    const SequenceSet visual_observations(std::move(observations), visual.lengths(), "train_mapper");
    m.visual = initialize_model(visual_observations, options.states, options.mixtures, options.covariance,
                                options.topology, options.initialization);
    run = train(m.visual, visual_observations, options.training, on_iteration);
    m.audio = remap(m.visual, visual_observations, audio, options.training);
  } else {
    RowMatrix frames(audio.total_frames(), audio.dim() + visual.dim());
    frames << audio.frames(), visual.frames();
    const SequenceSet joint_set(std::move(frames), audio.lengths(), "train_mapper");
    m.joint = initialize_model(joint_set, options.states, options.mixtures, options.covariance, options.topology,
                               options.initialization);
    run = train(m.joint, joint_set, options.training, on_iteration);
    m.audio = marginal(m.joint, 0, m.audio_dim);
  }
  return m;
}

}  // namespace avmap::hmm
