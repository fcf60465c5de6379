// Constrained MLLR (feature-space MLLR, "fMLLR"; Gales 1998, Computer Speech
// and Language 12, §3; for full covariances Povey & Saon 2006): speaker
// adaptation from a new speaker's audio alone. An affine transform of the
// speaker's feature vectors,
//   x̂_t = A x_t + b = W ξ_t,   W = [A b] (d×(d+1)),  ξ_t = [x_t; 1],
// is chosen to maximise their likelihood under a fixed GMM-HMM λ (the
// mapper's audio model), with the Jacobian of the transform:
//   L(W) = Σ_s log p(W ξ_s | λ) + T log|det A|.
// EM over λ's component posteriors γ_t(k) under the current transform gives
// the auxiliary function (terms free of W dropped)
//   Q(W) = β log|det A| − ½ Σ_k [tr(P_k W S_k Wᵀ) − 2 (P_k μ_k)ᵀ W s_k],
// with P_k = U_k⁻¹, β = Σ_{t,k} γ_t(k), s_k = Σ_t γ_t(k) ξ_t and
// S_k = Σ_t γ_t(k) ξ_t ξ_tᵀ (statistics of the *untransformed* features).
// Q is maximised one row w_i of W at a time (everything else fixed):
//   Q_i(w) = β log|c_i · w| − ½ w G_i wᵀ + w z_iᵀ,
//   G_i = Σ_k P_k(i,i) S_k,   z_i = Σ_k [(P_k μ_k)_i s_k − S_k Σ_{j≠i} P_k(j,i) w_jᵀ],
// where c_i is the cofactor row of A (taken as row i of A⁻ᵀ: Q_i's maximiser
// does not depend on its scale; 0 for the bias column). For diagonal P_k the
// cross term vanishes and this is Gales's update; with full P_k it is the
// same row update with the other rows' coupling in z_i (exact coordinate
// ascent). Its maximiser is w = (α c_i + z_i) G_i⁻¹ with α a root of
//   α² c G⁻¹ cᵀ + α c G⁻¹ z_iᵀ − β = 0,
// the root with the larger Q_i. Every row update maximises Q over that row,
// so Q, and with it L, never decreases; decreases beyond kLikelihoodSlack are
// counted (as Baum-Welch does), never taken as convergence.
//
// Forms: full (W unrestricted), block (A block-diagonal over consecutive
// blocks of dimensions, e.g. one block per feature stream), diagonal (A
// diagonal) — each row's free entries are its block's (or its diagonal) and
// its bias — and bias (A = I: the mean shift, solved in closed form,
//   (Σ_k n_k P_k) b = Σ_k P_k (n_k μ_k − A Σ_t γ_t(k) x_t)).
#pragma once

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"
#include "avmap/kernels/linalg.hpp"

#include <string_view>
#include <vector>

namespace avmap::hmm {

enum class TransformForm { full, block, diagonal, bias };
std::string_view to_string(TransformForm form) noexcept;  // "full", "block", "diagonal", "bias"
// Those names (and "diag"); throws avmap::Error naming `who`.
TransformForm parse_transform_form(std::string_view text, std::string_view who);

// x ↦ A x + b on feature vectors (frames are rows).
struct FeatureTransform {
  Eigen::MatrixXd matrix;  // A, d×d
  Eigen::VectorXd offset;  // b, d

  static FeatureTransform identity(Eigen::Index dim);
  Eigen::Index dim() const noexcept { return offset.size(); }
  RowMatrix apply(ConstRowMatrixRef frames) const;  // row t: (A x_t + b)ᵀ, the same bits whatever the other rows
  SequenceSet apply(const SequenceSet& data) const;
  double log_abs_determinant() const;  // log|det A|
};
// Throws avmap::Error naming `who` unless A is dim×dim, b has dim entries, all
// are finite and A is invertible.
void validate(const FeatureTransform& transform, Eigen::Index dim, std::string_view who);

struct CmllrOptions {
  TransformForm form = TransformForm::full;
  std::vector<int> blocks;   // block form: sizes of consecutive blocks summing to d (empty: one block, i.e. full)
  int max_iterations = 20;   // EM iterations (M-steps)
  double tolerance = 1e-6;   // on the relative increase of L(W)
  int row_sweeps = 3;        // passes of the row update per M-step
  double posterior_threshold = 1e-10;  // (frame, component) pairs below it are left out of the statistics
  int threads = 0;
};
// Throws avmap::Error naming `who` on options that cannot work for dimension `dim`.
void validate(const CmllrOptions& options, Eigen::Index dim, std::string_view who);

struct CmllrResult {
  FeatureTransform transform;
  std::vector<double> log_likelihoods;  // L(W) at each E-step: the first is the identity's, the last the result's
  int iterations = 0;                   // M-steps done
  bool converged = false;               // false: stopped at the iteration cap
  int decreases = 0;                    // E-steps whose L fell beyond kLikelihoodSlack (EM must not)
  Eigen::Index frames = 0;
};

// The transform maximising L(W) for `data` (untransformed features, the
// model's dimension) under `model`, by EM from the identity.
CmllrResult estimate_cmllr(const GmmHmm& model, const SequenceSet& data, const CmllrOptions& options = {});

// L(W) = Σ_s log p(A x_s + b | λ) + T log|det A|.
double adapted_log_likelihood(const GmmHmm& model, const SequenceSet& data, const FeatureTransform& transform, int threads = 0);

// ---- Regression classes (HTK's regression classes, one level) ----
// The components are clustered into classes by their means (k-means), and class r has its own W_r.
// The likelihood of x under component k of class r is N(A_r x + b_r; μ_k, U_k) |det A_r|, which is no
// longer a transform of the features but of the model: component k's Gaussian in the feature space is
//   N(x; A_r⁻¹ (μ_k − b_r), A_r⁻¹ U_k A_r⁻ᵀ)                            (model_space)
// with the same likelihood. EM: the posteriors under model_space(current W_r), then each class's
// M-step (cmllr_maximize) on its own components' statistics, from the global transform (estimated
// first). A class whose components hold fewer than min_class_frames of occupancy keeps the global
// transform. With one class it is estimate_cmllr.

// The class of every component: k-means (seed 0) of the means into min(count, K) classes.
std::vector<int> regression_classes(const GmmHmm& model, int count);

struct CmllrClassResult {
  std::vector<FeatureTransform> transforms;  // per class
  std::vector<int> classes;                  // per component
  std::vector<double> class_frames;          // per class: its components' occupancy at the last M-step
  std::vector<char> estimated;               // per class: its own transform (else the global one)
  CmllrResult global;                        // the global transform's EM, first
  std::vector<double> log_likelihoods;       // the class EM's L at each E-step (the first: the global transform's)
  int iterations = 0;
  bool converged = false;
  int decreases = 0;
};
CmllrClassResult estimate_cmllr_classes(const GmmHmm& model, const SequenceSet& data, const std::vector<int>& classes,
                                        const CmllrOptions& options, double min_class_frames);

// `model` with component k's Gaussian in the feature space of class transforms[classes[k]] (above); a
// diagonal model stays diagonal where every transform's A is diagonal, and becomes full otherwise.
GmmHmm model_space(const GmmHmm& model, const std::vector<FeatureTransform>& transforms, const std::vector<int>& classes);
// The mapper whose audio model is model_space of its own (with_audio_maps, M_k = A_r⁻¹): its joint
// model's regressions read the audio through each class's transform.
CrossModalHmm with_class_transforms(const CrossModalHmm& mapper, const std::vector<FeatureTransform>& transforms,
                                    const std::vector<int>& classes);
// The free parameters of one transform of this form (a class's default minimum frames is 4× that).
Eigen::Index free_parameters(TransformForm form, Eigen::Index dim, const std::vector<int>& blocks);

// ---- Building blocks (public for tests) ----

struct CmllrStatistics {
  double frames = 0.0;                  // β = Σ γ over the kept pairs
  Eigen::VectorXd occupancy;            // K: n_k
  Eigen::MatrixXd first;                // (d+1)×K: s_k = Σ_t γ_t(k) ξ_t
  std::vector<Eigen::MatrixXd> second;  // K of (d+1)×(d+1): S_k = Σ_t γ_t(k) ξ_t ξ_tᵀ
};
// From the untransformed `data` and component posteriors (T_total×K, in data order).
CmllrStatistics cmllr_statistics(const SequenceSet& data, const RowMatrix& posteriors, double posterior_threshold = 1e-10,
                                 int threads = 0);
// The same from the engine's full-covariance component statistics of those posteriors.
struct ComponentStatistics;
CmllrStatistics cmllr_statistics(const ComponentStatistics& statistics);

// Q(W) above (without the terms free of W).
double cmllr_auxiliary(const GmmHmm& model, const CmllrStatistics& statistics, const FeatureTransform& transform);

// One M-step from `transform`: options.row_sweeps passes of the row update in
// the options' form (bias: the closed form); Q never decreases.
void cmllr_maximize(const GmmHmm& model, const CmllrStatistics& statistics, const CmllrOptions& options, FeatureTransform& transform);

}  // namespace avmap::hmm
