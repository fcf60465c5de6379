#include "avmap/hmm/cross_modal.hpp"

#include "delta_trajectory.hpp"
#include "synthesis.hpp"

#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/kernels/block_tridiagonal.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"
#include "avmap/hmm/threads.hpp"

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
using detail::check_audio;
using detail::Decoded;
using detail::decode_one;
using detail::HmmiEm;
using detail::JointPrecisions;
using detail::LmsRegression;
using detail::MlpgEm;
namespace {


// R-HMM's observations: [v_t, Δv_t] of every sequence.
SequenceSet delta_observations(const SequenceSet& visual);

}  // namespace

std::string_view to_string(MappingMethod method) noexcept {
  switch (method) {
    case MappingMethod::rhmm: return "rhmm";
    case MappingMethod::lms: return "lms";
    case MappingMethod::hmmi: return "hmmi";
    case MappingMethod::lms_mlpg: return "lms-mlpg";
    case MappingMethod::hmmi_mlpg: return "hmmi-mlpg";
  }
  return "hmmi";
}

std::string_view display_name(MappingMethod method) noexcept {
  switch (method) {
    case MappingMethod::rhmm: return "R-HMM";
    case MappingMethod::lms: return "LMS-HMM";
    case MappingMethod::hmmi: return "HMMI";
    case MappingMethod::lms_mlpg: return "LMS-MLPG";
    case MappingMethod::hmmi_mlpg: return "HMMI-MLPG";
  }
  return "HMMI";
}

MappingMethod parse_mapping_method(std::string_view text, std::string_view who) {
  if (text == "rhmm" || text == "r-hmm") return MappingMethod::rhmm;
  if (text == "lms" || text == "lms-hmm") return MappingMethod::lms;
  if (text == "hmmi") return MappingMethod::hmmi;
  if (text == "lms-mlpg" || text == "lms_mlpg") return MappingMethod::lms_mlpg;
  if (text == "hmmi-mlpg" || text == "hmmi_mlpg") return MappingMethod::hmmi_mlpg;
  fail("{}: unknown method '{}' (expected rhmm, lms, hmmi, lms-mlpg or hmmi-mlpg)", who, text);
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
      kernels::regularize_covariance(u, variance, options.regularization, stats.occupancy(k));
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

namespace {
RowMatrix smooth_window(const GmmHmm& model, std::span<const int> components, const Eigen::RowVectorXd* previous) {
  if (model.dim % 2 != 0) fail("smooth_trajectory: the model has odd dimension {}, expected [v, Δv]", model.dim);
  // Precision P_k and P_k μ_k of each component, computed when first used.
  std::vector<Eigen::MatrixXd> precision(std::size_t(model.components()));
  std::vector<Eigen::VectorXd> weighted_mean(std::size_t(model.components()));
  return detail::delta_trajectory(
      model.dim / 2, Eigen::Index(components.size()), previous,
      [&](Eigen::Index t, Eigen::MatrixXd& p, Eigen::VectorXd& b) {
        const int k = components[std::size_t(t)];
        if (k < 0 || k >= model.components()) fail("smooth_trajectory: component {} out of range", k);
        if (precision[std::size_t(k)].size() == 0) {
          precision[std::size_t(k)] = kernels::cholesky(model.covariance_of(k), fmt::format("smooth_trajectory: covariance of component {}", k))
                                          .solve(Eigen::MatrixXd::Identity(model.dim, model.dim));
          weighted_mean[std::size_t(k)] = precision[std::size_t(k)] * model.means.col(k);
        }
        p = precision[std::size_t(k)];
        b = weighted_mean[std::size_t(k)];
      },
      "smooth_trajectory");
}

}  // namespace

RowMatrix smooth_trajectory(const GmmHmm& model, std::span<const int> components) { return smooth_window(model, components, nullptr); }

RowMatrix smooth_trajectory(const GmmHmm& model, std::span<const int> components, const Eigen::RowVectorXd& previous) {
  return smooth_window(model, components, &previous);
}

RowMatrix conditional_mean(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, std::span<const int> states) {
  if (audio_dim < 1 || audio_dim >= joint.dim) fail("conditional_mean: audio dimension {} for a joint model of {}", audio_dim, joint.dim);
  if (audio.cols() != audio_dim) fail("conditional_mean: audio has {} dimensions, expected {}", audio.cols(), audio_dim);
  if (Eigen::Index(states.size()) != audio.rows()) fail("conditional_mean: {} states for {} frames", states.size(), audio.rows());
  const GmmHmm audio_model = marginal(joint, 0, audio_dim);
  RowMatrix log_joint(audio.rows(), audio_model.components());
  EmissionScratch w;
  Emissions(audio_model).log_joint(audio, log_joint, w);
  return LmsRegression(joint, audio_dim).conditional_mean(audio, states, log_joint);
}

RowMatrix hmmi_m_step(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, const RowMatrix& posteriors) {
  const JointPrecisions precisions(joint, audio_dim);
  detail::JointScratch w;
  return HmmiEm(precisions).m_step(posteriors, precisions.cross_only(audio), w);
}

HmmiResult hmmi_refine(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, RowMatrix start,
                       const HmmiOptions& options) {
  if (audio_dim < 1 || audio_dim >= joint.dim) fail("hmmi_refine: audio dimension {} for a joint model of {}", audio_dim, joint.dim);
  const JointPrecisions precisions(joint, audio_dim);
  return HmmiEm(precisions).refine(audio, std::move(start), options);
}

namespace {
// The precisions of a joint model on [a; v; Δv], after checking its and the audio's dimensions.
JointPrecisions trajectory_precisions(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, std::string_view who) {
  if (audio_dim < 1 || audio_dim >= joint.dim || (joint.dim - audio_dim) % 2 != 0)
    fail("{}: audio dimension {} for a joint model on [a; v; Δv] of {}", who, audio_dim, joint.dim);
  if (audio.cols() != audio_dim) fail("{}: audio has {} dimensions, expected {}", who, audio.cols(), audio_dim);
  return JointPrecisions(joint, audio_dim);
}
}  // namespace

RowMatrix mlpg_trajectory(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, const RowMatrix& posteriors) {
  const JointPrecisions precisions = trajectory_precisions(joint, audio_dim, audio, "mlpg_trajectory");
  if (posteriors.rows() != audio.rows() || posteriors.cols() != joint.components())
    fail("mlpg_trajectory: posteriors are {}×{}, expected {}×{}", posteriors.rows(), posteriors.cols(), audio.rows(), joint.components());
  detail::JointScratch w;
  return MlpgEm(precisions).trajectory_step(posteriors, precisions.cross_only(audio), w, nullptr);
}

HmmiResult mlpg_refine(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, RowMatrix start, const HmmiOptions& options) {
  const JointPrecisions precisions = trajectory_precisions(joint, audio_dim, audio, "mlpg_refine");
  return MlpgEm(precisions).refine(audio, std::move(start), options);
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
  } else if (is_trajectory(m.method)) {
    validate(m.joint, who);
    if (m.joint.dim != m.audio_dim + 2 * m.visual_dim)
      fail("{}: {} joint model has dimension {}, expected {} + 2 × {} ([a; v; Δv])", who, to_string(m.method), m.joint.dim, m.audio_dim,
           m.visual_dim);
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
  const Decoded d = decode_one(*cache.audio, cache.audio_chain, cache.audio_mixtures, audio_frames, cache.scratch.local());
  if (method == MappingMethod::rhmm) return smooth_trajectory(visual, detail::path_components(d.path, cache.audio_mixtures));
  HmmiResult refined;
  if (is_trajectory(method)) {
    const MlpgEm mlpg = cache.mlpg();
    const std::vector<int> components = detail::path_components(d.path, cache.audio_mixtures);
    if (method == MappingMethod::lms_mlpg) return mlpg.component_trajectory(cache.joint->cross_only(audio_frames), components);
    // hmmi-mlpg: the sentence's c_tk serve both the start and the EM.
    const JointPrecisions::Sentence s = cache.joint->sentence(audio_frames, d.log_joint, cache.scratch.local());
    refined = mlpg.refine(s, mlpg.component_trajectory(s, components), hmmi);
  } else {
    const std::vector<int> states(d.path.states.begin(), d.path.states.end());
    RowMatrix estimate = cache.lms->conditional_mean(audio_frames, states, d.log_joint);
    if (method == MappingMethod::lms) return estimate;
    // The audio model of LMS-HMM and HMMI is the joint's marginal: its log-joints are HMMI's audio part.
    refined = cache.hmmi().refine(audio_frames, std::move(estimate), hmmi, d.log_joint);
  }
  if (report) {
    report->hmmi_iterations = refined.iterations;
    report->hmmi_converged = refined.converged;
    report->hmmi_decreases = refined.decreases;
    report->log_likelihoods = refined.log_likelihoods;
  }
  return std::move(refined.visual);
}

HmmiResult CrossModalHmm::fine_tune(ConstRowMatrixRef audio_frames, RowMatrix start) const {
  if (!is_joint(method)) fail("fine_tune: an R-HMM mapper has no joint model");
  check_audio(*this, audio_frames, "fine_tune");
  const std::shared_ptr<const SynthesisCache> cache = cache_for_synthesis();
  if (is_trajectory(method)) return cache->mlpg().refine(audio_frames, std::move(start), hmmi);
  return cache->hmmi().refine(audio_frames, std::move(start), hmmi);
}

std::vector<RowMatrix> CrossModalHmm::synthesize(const SequenceSet& audio_set, int threads,
                                                 std::vector<SynthesisReport>* reports) const {
  const std::shared_ptr<const SynthesisCache> cache = cache_for_synthesis();
  std::vector<RowMatrix> out(std::size_t(audio_set.size()));
  if (reports) reports->assign(std::size_t(audio_set.size()), SynthesisReport{});
  tbb::task_arena arena(worker_threads(threads, "synthesize"));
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
  m.regularization = options.training.regularization;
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

namespace {
// LMS-HMM and HMMI: the HMM on [a; v]; the MLPG mappers: on [a; v; Δv]. Baum-Welch from `start`, or from
// the k-means initialisation.
CrossModalHmm train_joint(CrossModalHmm m, const GmmHmm* start, const SequenceSet& audio, const SequenceSet& visual,
                          const MapperOptions& options, const IterationCallback& on_iteration, TrainingReport* report) {
  std::optional<SequenceSet> deltas;
  if (is_trajectory(options.method)) deltas = delta_observations(visual);
  const SequenceSet& visual_part = deltas ? *deltas : visual;
  RowMatrix frames(audio.total_frames(), audio.dim() + visual_part.dim());
  frames << audio.frames(), visual_part.frames();
  const SequenceSet joint_set(std::move(frames), audio.lengths(), "train_mapper");
  m.joint = start ? *start
                  : initialize_model(joint_set, options.states, options.mixtures, options.covariance, options.topology, options.initialization);
  TrainingReport run = train(m.joint, joint_set, options.training, on_iteration);
  if (report) *report = std::move(run);
  m.audio = marginal(m.joint, 0, m.audio_dim);
  m.prepare();
  return m;
}
}  // namespace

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
  return train_joint(untrained_mapper(audio, visual, options), nullptr, audio, visual, options, on_iteration, report);
}

CrossModalHmm with_audio_maps(const CrossModalHmm& mapper, const std::vector<Eigen::MatrixXd>& maps, const Eigen::MatrixXd& means) {
  const int a = mapper.audio_dim, count = mapper.audio.components();
  if (int(maps.size()) != count || means.rows() != a || means.cols() != count)
    fail("with_audio_maps: {} maps and {}×{} means for {} components of {} audio dimensions", maps.size(), means.rows(), means.cols(),
         count, a);
  bool diagonal = mapper.audio.covariance == CovarianceType::diagonal;
  for (const auto& m : maps) {
    if (m.rows() != a || m.cols() != a || !m.allFinite()) fail("with_audio_maps: a map is not a finite {}×{} matrix", a, a);
    diagonal = diagonal && m.isDiagonal(0.0);
  }
  if (!means.allFinite()) fail("with_audio_maps: the means hold a NaN or infinite value");
  CrossModalHmm m = mapper;
  if (is_joint(m.method)) {
    if (m.joint.covariance != CovarianceType::full) fail("with_audio_maps: a joint model needs full covariances");
    for (int k = 0; k < count; ++k) {
      const Eigen::MatrixXd& map = maps[std::size_t(k)];
      Eigen::MatrixXd& u = m.joint.covariances[std::size_t(k)];
      const Eigen::Index v = u.rows() - a;
      const Eigen::MatrixXd uaa = map * u.topLeftCorner(a, a) * map.transpose();
      u.topLeftCorner(a, a) = 0.5 * (uaa + uaa.transpose());
      u.topRightCorner(a, v) = (map * u.topRightCorner(a, v)).eval();
      u.bottomLeftCorner(v, a) = u.topRightCorner(a, v).transpose();
    }
    m.joint.means.topRows(a) = means;
    m.audio = marginal(m.joint, 0, a);
  } else {
    GmmHmm& audio = m.audio;
    audio.means = means;
    if (!diagonal && audio.covariance == CovarianceType::diagonal) {
      audio.covariances.clear();
      for (int k = 0; k < count; ++k) audio.covariances.push_back(mapper.audio.covariance_of(k));
      audio.covariance = CovarianceType::full;
      audio.variances.resize(0, 0);
    }
    for (int k = 0; k < count; ++k) {
      const Eigen::MatrixXd& map = maps[std::size_t(k)];
      if (diagonal) {
        audio.variances.col(k) = map.diagonal().array().square() * audio.variances.col(k).array();
      } else {
        const Eigen::MatrixXd u = map * audio.covariances[std::size_t(k)] * map.transpose();
        audio.covariances[std::size_t(k)] = 0.5 * (u + u.transpose());
      }
    }
  }
  m.synthesis_cache.reset();
  m.prepare();
  return m;
}

CrossModalHmm retrain_mapper(const CrossModalHmm& start, const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options,
                             const IterationCallback& on_iteration, TrainingReport* report) {
  check_pairs(audio, visual, "retrain_mapper");
  if (start.method != options.method || start.audio_dim != audio.dim() || start.visual_dim != visual.dim())
    fail("retrain_mapper: the mapper ({}, {} audio and {} visual dimensions) is not of these options and data ({}, {} and {})",
         to_string(start.method), start.audio_dim, start.visual_dim, to_string(options.method), audio.dim(), visual.dim());
  if (options.method == MappingMethod::rhmm) return remapped_mapper(audio, visual, options, start.visual, delta_observations(visual));
  return train_joint(untrained_mapper(audio, visual, options), &start.joint, audio, visual, options, on_iteration, report);
}

}  // namespace avmap::hmm
