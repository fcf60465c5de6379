// MLLR of a GMM-HMM's means (Leggetter & Woodland 1995, Computer Speech and
// Language 9(2); HTK's HERest -u m with one global transform): every mean is
// moved by one affine map, μ̂_k = W ξ_k with ξ_k = [μ_k; 1] and W d × (d + 1),
// chosen to maximise log p(X | λ̂) over W alone (π, A, c and U fixed), by EM.
// With γ_t(k) the component posteriors under the current λ̂, n_k = Σ_t γ_t(k),
// s_k = Σ_t γ_t(k) x_t and P_k = U_k⁻¹, the M-step maximises
//   Q(W) = Σ_k [ξ_kᵀ Wᵀ P_k s_k − ½ n_k ξ_kᵀ Wᵀ P_k W ξ_k],
// a concave quadratic in W. Row i of W, the others fixed, solves
//   (Σ_k n_k (P_k)_ii ξ_k ξ_kᵀ) w_i = Σ_k ξ_k ((P_k s_k)_i − n_k Σ_{j≠i} (P_k)_ij w_jᵀ ξ_k),
// exact in one sweep for diagonal covariances; full ones sweep the rows until
// Q stops rising (block coordinate ascent: Q never falls). Where the
// components do not determine W (fewer than d + 1 with data: a mean transform
// needs d + 1 independent centres), a ridge of 1e-8 of each row's trace pulls
// the undetermined directions to the identity transform.
//
// Unlike CMLLR (cmllr.hpp) it changes the model, not the features: the
// adapted means go to the mapper by with_audio_means (map_adaptation.hpp),
// which keeps the joint covariances, so the visual side follows as for MAP.
//
// MLLR of the variances (Gales & Woodland 1996, Computer Speech and Language
// 10(4); HTK's HERest -u v with one global transform), after the means:
// Û_k = L_k H L_kᵀ with U_k = L_k L_kᵀ the trained covariance's Cholesky
// factor and H one d × d symmetric positive-definite matrix (diagonal for a
// diagonal model), the means μ̂_k fixed. Given the posteriors, the M-step is
// exact: with y = L_k⁻¹ (x − μ̂_k), H = Σ_k Σ_t γ_t(k) y yᵀ / Σ_k n_k (the
// diagonal of it for a diagonal model), so EM never lowers the likelihood.
// In a joint model the audio part of every component is mapped by
// M_k = L_k H^½ L_k⁻¹ (H^½ symmetric) about its mean: Û^aa = M U^aa Mᵀ =
// L H Lᵀ and Û^av = M U^av, the visual block kept. The target's audio
// deviations are the trained ones through M_k, and the regression of the
// visual part on the audio, Û^va (Û^aa)⁻¹ = U^va (U^aa)⁻¹ M_k⁻¹, undoes M_k
// first (with_audio_variance_transform).
#pragma once

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"

#include <Eigen/Core>

#include <string_view>
#include <vector>

namespace avmap::hmm {

struct MllrOptions {
  int max_iterations = 20;
  double tolerance = 1e-6;  // on the relative increase of log p(X | λ̂)
  double posterior_threshold = 1e-10;
  int threads = 0;
};

struct MllrResult {
  Eigen::MatrixXd transform;           // W, d × (d + 1): [A b], μ̂ = A μ + b
  Eigen::MatrixXd means;               // d × K: μ̂_k = W ξ_k
  std::vector<double> log_likelihoods; // log p(X | λ̂) at each E-step (the first: the trained means)
  int iterations = 0;
  bool converged = false;
  int decreases = 0;                   // beyond kLikelihoodSlack (EM must not)
};

// Throws avmap::Error naming `who` on bad EM settings.
void validate(const MllrOptions& options, std::string_view who);

// The MLLR mean transform of `model` for `data`, by EM from the identity.
MllrResult mllr_means(const GmmHmm& model, const SequenceSet& data, const MllrOptions& options = {});

struct MllrVarianceResult {
  Eigen::MatrixXd transform;            // H, d × d
  std::vector<double> log_likelihoods;  // log p(X | λ̂) at each E-step (the first: H = I)
  int iterations = 0;
  bool converged = false;
  int decreases = 0;
};
// The MLLR variance transform of `model` (its means already adapted) for `data`, by EM from H = I.
MllrVarianceResult mllr_variances(const GmmHmm& model, const SequenceSet& data, const MllrOptions& options = {});
// `model` with Û_k = L_k H L_kᵀ.
GmmHmm with_variance_transform(const GmmHmm& model, const Eigen::MatrixXd& h);
// A mapper whose audio HMM has Û_k (its means as they are): R-HMM's audio HMM; the joint model's audio
// block mapped by M_k (above), its audio marginal taken again.
CrossModalHmm with_audio_variance_transform(const CrossModalHmm& mapper, const Eigen::MatrixXd& h);

}  // namespace avmap::hmm
