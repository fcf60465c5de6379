// The three cross-modal HMM audio-to-visual mappings compared by Fu et al.
// 2005 (§II; SPEC §1.2–1.4):
//   R-HMM   Brand's remapping HMM: a visual HMM on [v, Δv], its audio twin by
//           remapping (eq. 2), synthesis by audio Viterbi and the maximum-
//           likelihood smooth trajectory (eq. 3);
//   LMS-HMM Chen & Rao: a joint [a; v] HMM, audio Viterbi, and the
//           conditional mean E[v | a, state] (eq. 5 with SPEC's corrected
//           regression in place of eq. 6);
//   HMMI    Choi & Hwang: the same joint HMM, with the visual sequence
//           re-estimated by EM from the LMS-HMM start (eq. 7).
// And two beyond the paper (SPEC §1.5; Toda, Black & Tokuda 2008):
//   lms-mlpg   a joint HMM on [a; v; Δv], audio Viterbi, and the maximum-
//              likelihood trajectory of the Viterbi components' conditional
//              Gaussians of [v; Δv] given a (R-HMM's block-tridiagonal solve);
//   hmmi-mlpg  the same model, with that trajectory re-estimated by EM over
//              soft component posteriors from the lms-mlpg start.
#pragma once

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/initialize.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"

#include <memory>
#include <span>
#include <string_view>
#include <vector>

namespace avmap::hmm {

enum class MappingMethod { rhmm, lms, hmmi, lms_mlpg, hmmi_mlpg };
inline constexpr MappingMethod kMappingMethods[] = {MappingMethod::rhmm, MappingMethod::lms, MappingMethod::hmmi, MappingMethod::lms_mlpg,
                                                    MappingMethod::hmmi_mlpg};
std::string_view to_string(MappingMethod method) noexcept;  // "rhmm", "lms", "hmmi", "lms-mlpg", "hmmi-mlpg"
std::string_view display_name(MappingMethod method) noexcept;  // "R-HMM", "LMS-HMM", "HMMI", "LMS-MLPG", "HMMI-MLPG"
// Those names (also "r-hmm", "lms-hmm", "lms_mlpg", "hmmi_mlpg"); throws naming `who`.
MappingMethod parse_mapping_method(std::string_view text, std::string_view who);
// Every method but R-HMM trains one joint HMM on audio and visual.
constexpr bool is_joint(MappingMethod m) noexcept { return m != MappingMethod::rhmm; }
// lms-mlpg and hmmi-mlpg: the joint HMM is on [a; v; Δv] and synthesis solves for the trajectory.
constexpr bool is_trajectory(MappingMethod m) noexcept { return m == MappingMethod::lms_mlpg || m == MappingMethod::hmmi_mlpg; }
// HMMI and hmmi-mlpg refine their estimate by EM at synthesis (HmmiOptions, SynthesisReport).
constexpr bool refines(MappingMethod m) noexcept { return m == MappingMethod::hmmi || m == MappingMethod::hmmi_mlpg; }
// The method whose training gives this one's model: HMMI shares LMS-HMM's, hmmi-mlpg lms-mlpg's.
constexpr MappingMethod model_method(MappingMethod m) noexcept {
  return m == MappingMethod::hmmi ? MappingMethod::lms : m == MappingMethod::hmmi_mlpg ? MappingMethod::lms_mlpg : m;
}

struct HmmiOptions {
  int max_iterations = 50;
  double tolerance = 1e-7;  // on the relative change of log p(a, v̂ | λ)
};

struct MapperOptions {
  MappingMethod method = MappingMethod::hmmi;
  int states = 8;
  int mixtures = 1;
  CovarianceType covariance = CovarianceType::full;
  Topology topology = Topology::ergodic;
  TrainingOptions training;
  InitializationOptions initialization;
  HmmiOptions hmmi;
};

// What one synthesis did (HMMI and hmmi-mlpg only: the EM over the visual sequence).
struct SynthesisReport {
  int hmmi_iterations = 0;            // M-steps done
  bool hmmi_converged = false;           // false: stopped at the iteration cap
  int hmmi_decreases = 0;               // M-steps that lowered log p(a, v̂ | λ) (EM must not)
  std::vector<double> log_likelihoods;  // log p(a, v̂ | λ) before and after each M-step
};

struct SynthesisCache;  // cross_modal.cpp

struct HmmiResult {
  RowMatrix visual;
  int iterations = 0;
  bool converged = false;
  int decreases = 0;
  std::vector<double> log_likelihoods;
};

// A trained mapper. R-HMM keeps `visual` (on [v, Δv], 2K dims) and `audio`
// (remapped); LMS-HMM and HMMI keep `joint` (on [a; v]) and `audio` (its
// marginal); lms-mlpg and hmmi-mlpg `joint` on [a; v; Δv] and its marginal.
struct CrossModalHmm {
  MappingMethod method = MappingMethod::hmmi;
  int audio_dim = 0;
  int visual_dim = 0;
  GmmHmm visual;
  GmmHmm audio;
  GmmHmm joint;
  HmmiOptions hmmi;
  // How its covariances were regularised in training (recorded, not used at synthesis).
  kernels::CovarianceRegularization regularization;

  // What synthesis computes from the HMMs once (factorised audio densities
  // and chain, LMS-HMM's regressions, HMMI's joint precisions), shared by
  // copies. train_mapper and io::load_mapper prepare it; a mapper whose HMMs
  // are changed afterwards must call prepare() again; without it, every
  // synthesize call computes its own (the results are the same).
  std::shared_ptr<const SynthesisCache> synthesis_cache;
  void prepare();
  // The preparation synthesis uses: synthesis_cache where it serves this method, else a new one.
  std::shared_ptr<const SynthesisCache> cache_for_synthesis() const;

  // The visual trajectory (T×K) for one audio sequence (T×D).
  RowMatrix synthesize(ConstRowMatrixRef audio_frames, SynthesisReport* report = nullptr) const;
  // Every sequence of `audio`, in parallel (TBB).
  std::vector<RowMatrix> synthesize(const SequenceSet& audio_set, int threads = 0,
                                    std::vector<SynthesisReport>* reports = nullptr) const;
  // HMMI's EM over the visual sequence alone, from `start` (Table II's HMMI*:
  // fine-tuning of the LMS-HMM estimate), with this mapper's HMMI options;
  // for a trajectory mapper, hmmi-mlpg's EM.
  HmmiResult fine_tune(ConstRowMatrixRef audio_frames, RowMatrix start) const;

 private:
  RowMatrix synthesize(const SynthesisCache& cache, ConstRowMatrixRef audio_frames, SynthesisReport* report) const;
};

// Throws avmap::Error naming `who` unless audio and visual hold the same
// number of sequences of equal lengths.
void check_pairs(const SequenceSet& audio, const SequenceSet& visual, std::string_view who);

// Trains a mapper on frame-synchronous (audio, visual) sequence pairs.
// `report`, when given, receives the Baum-Welch run of the trained HMM.
CrossModalHmm train_mapper(const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options,
                           const IterationCallback& on_iteration = {}, TrainingReport* report = nullptr);

// A mapper whose audio model's component k is the trained one seen through a ↦ means_k + M_k (a − μ_k)
// (μ_k its trained audio mean, M_k = maps[k] invertible): mean means_k, covariance M_k U_k M_kᵀ; in a
// joint model the audio block's cross-covariance M_k U^av_k, the visual block kept, so E[v | a, k] reads
// the audio through M_k⁻¹; the audio marginal taken again. (Model-space adaptation: CMLLR's regression
// classes and MLLR's variance transform; a diagonal audio HMM stays diagonal where every M_k is.)
CrossModalHmm with_audio_maps(const CrossModalHmm& mapper, const std::vector<Eigen::MatrixXd>& maps, const Eigen::MatrixXd& means);

// Trains `start` (a mapper of these options' method and sizes) further on new audio of the same visual
// sequences (speaker-adaptive training's model update): the joint HMM by Baum-Welch from start's
// parameters; R-HMM's audio HMM remapped from start's visual HMM, which sees no audio and is kept.
CrossModalHmm retrain_mapper(const CrossModalHmm& start, const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options,
                             const IterationCallback& on_iteration = {}, TrainingReport* report = nullptr);

// R-HMM's visual HMM on [v, Δv] (what train_mapper trains first for R-HMM):
// the same model train_mapper would train from these sequences and options.
GmmHmm train_visual_model(const SequenceSet& visual, const MapperOptions& options, const IterationCallback& on_iteration = {},
                          TrainingReport* report = nullptr);
// An R-HMM mapper from a visual HMM already trained by train_visual_model on
// the same visual sequences and options (a sweep over audio feature sets
// trains it once): only the remapping (eq. 2) is done here.
CrossModalHmm train_mapper(const SequenceSet& audio, const SequenceSet& visual, const MapperOptions& options, GmmHmm visual_model);

// Validates a mapper (shapes of its HMMs against its dimensions).
void validate(const CrossModalHmm& mapper, std::string_view who);

// ---- Building blocks (public for tests and for other mappers) ----

// [v_t, v_t − v_{t−1}] per frame, Δv_0 = 0: T×2K.
RowMatrix with_deltas(ConstRowMatrixRef visual);

// The marginal HMM over dimensions [first, first + count) of `model`
// (same π, A, c; sub-vectors of the means, sub-blocks of the covariances).
GmmHmm marginal(const GmmHmm& model, int first, int count);

// R-HMM remapping (eq. 2 with v_t replaced by a_t): an HMM with the chain and
// weights of `visual_model` and the audio means and covariances weighted by
// the visual HMM's component posteriors on the training set.
GmmHmm remap(const GmmHmm& visual_model, const SequenceSet& visual_observations, const SequenceSet& audio,
             const TrainingOptions& options);

// The maximum-likelihood trajectory of eq. 3: argmax_v Σ_t log N([v_t; v_t −
// v_{t−1}]; μ_k(t), U_k(t)) for component k(t) of a model on [v, Δv], solved
// as the block-tridiagonal SPD system (Wᵀ P W) v = Wᵀ P μ in O(T·K³).
RowMatrix smooth_trajectory(const GmmHmm& visual_model, std::span<const int> components);
// The same over a window whose previous frame is fixed at `previous` (the Δv
// of its first frame is taken from it): a stream's sliding-window smoother.
RowMatrix smooth_trajectory(const GmmHmm& visual_model, std::span<const int> components, const Eigen::RowVectorXd& previous);

// LMS-HMM: v̂_t = Σ_m w_m (μ^v_m + U^va_m (U^aa_m)⁻¹ (a_t − μ^a_m)) over the
// mixtures m of state q_t, w_m ∝ c_m N(a_t; μ^a_m, U^aa_m).
RowMatrix conditional_mean(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, std::span<const int> states);

// One HMMI M-step: given component posteriors γ_t(k) (T×K) of the joint
// model on [a_t; v̂_t], the v̂ maximising Baum's auxiliary function,
//   v̂_t = (Σ_k γ_t(k) P^vv_k)⁻¹ Σ_k γ_t(k) (P^vv_k μ^v_k − P^va_k (a_t − μ^a_k)).
RowMatrix hmmi_m_step(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, const RowMatrix& posteriors);

// HMMI EM from `start` until the relative increase of log p(a, v̂ | λ) is
// below the tolerance (a decrease beyond kLikelihoodSlack is counted, never
// convergence) or the iteration cap.
HmmiResult hmmi_refine(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, RowMatrix start,
                       const HmmiOptions& options);

// The MLPG mappers' M-step (SPEC §1.5) for a joint model on [a; v; Δv]: given component posteriors γ_t(k)
// (T×K), the trajectory v (T×visual) maximising Σ_t Σ_k γ_t(k) log N([a_t; v_t; v_t − v_{t−1}]; μ_k, U_k)
// (Δv_0 = 0): (Wᵀ P̄ W) v = Wᵀ b̄ with P̄_t = Σ_k γ D_k⁻¹, b̄_t = Σ_k γ D_k⁻¹ E_tk. A one-hot γ on the
// Viterbi components is lms-mlpg's trajectory.
RowMatrix mlpg_trajectory(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, const RowMatrix& posteriors);

// hmmi-mlpg's EM from `start` (T×visual), as hmmi_refine: log p(a, W v | λ) never decreases.
HmmiResult mlpg_refine(const GmmHmm& joint, int audio_dim, ConstRowMatrixRef audio, RowMatrix start, const HmmiOptions& options);

}  // namespace avmap::hmm
