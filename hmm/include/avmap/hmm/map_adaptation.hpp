// MAP adaptation of a GMM-HMM's means (Gauvain & Lee 1994, IEEE Trans.
// Speech Audio Proc. 2(2)): each mean has the prior N(μ_k, U_k / τ) centred on
// the trained mean, and EM maximises log p(X | λ̂) + Σ_k log N(μ̂_k; μ_k, U_k/τ)
// over the means μ̂ alone (π, A, c and U fixed). The M-step, with γ_t(k) the
// component posteriors under the current λ̂,
//   μ̂_k = (τ μ_k + Σ_t γ_t(k) x_t) / (τ + Σ_t γ_t(k)),
// moves a component with much data to its data and leaves one without data at
// its trained mean: τ → ∞ is the unadapted model, τ = 0 the ML means.
//
// For a mapper (with_audio_means): the adapted means replace the audio HMM's
// and, for the joint methods, the audio part of the joint model's means. The
// joint covariances, and so LMS-HMM's regressions U^va (U^aa)⁻¹ and HMMI's and
// MLPG's precisions, are kept; the regression offsets μ^v − R μ^a follow the
// adapted audio means, so E[v | a] is the trained speaker's mapping applied to
// the new voice's audio measured from its own component centres.
#pragma once

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"

#include <vector>

namespace avmap::hmm {

struct MapOptions {
  double prior_weight = 10.0;  // τ, in frames
  int max_iterations = 10;
  double tolerance = 1e-6;     // on the relative increase of the MAP objective
  double posterior_threshold = 1e-10;
  int threads = 0;
};

struct MapResult {
  Eigen::MatrixXd means;            // d×K: μ̂
  std::vector<double> objectives;   // log p(X | λ̂) + log prior(μ̂) at each E-step (the first: the trained means)
  int iterations = 0;
  bool converged = false;
  int decreases = 0;                // beyond kLikelihoodSlack (EM must not)
};

// Throws avmap::Error naming `who` on a negative or non-finite τ or bad EM settings.
void validate(const MapOptions& options, std::string_view who);

// MAP means of `model` for `data`, by EM from the trained means.
MapResult map_means(const GmmHmm& model, const SequenceSet& data, const MapOptions& options = {});

// The mapper with its audio means (d×K) replaced as above, prepared for synthesis.
CrossModalHmm with_audio_means(const CrossModalHmm& mapper, const Eigen::MatrixXd& audio_means);

}  // namespace avmap::hmm
