// HMMI's EM at synthesis (Fu et al. §III-C), and the MLPG mappers' EM over
// the trajectory (SPEC §1.5): from a start, alternately the posteriors γ of
// the joint model on [a; y] and the y that maximises Σ_t Σ_k γ log N, until
// log p(a, y | λ) stops rising. HmmiEm: y = v̂, solved frame by frame;
// MlpgEm: y = W v = [v; Δv], solved for the whole trajectory v. Both run on
// a JointPrecisions of their joint model. Private to hmm/.
#pragma once

#include "avmap/hmm/cross_modal.hpp"

#include "joint_precisions.hpp"

#include <span>

namespace avmap::hmm::detail {

// Where a sentence sits in a stream (StreamingSynthesizer's window): the chain with the distribution of
// its first frame's state given the decided frames before it, and (trajectory models) the last decided
// frame. Offline synthesis: neither.
struct SynthesisWindow {
  const Chain* chain = nullptr;               // null: the model's chain
  const Eigen::RowVectorXd* previous = nullptr;  // null: Δv_0 = 0
};

// The EM loop both refinements share: `score_next(estimate) → (next estimate, its log-likelihood)` is
// one M-step and the E-step after it. A decrease is never convergence (EM must not lower
// log p(a, y | λ)); it is counted.
template <class Step>
HmmiResult run_em(RowMatrix start, double first, const HmmiOptions& options, Step&& step) {
  HmmiResult result;
  result.visual = std::move(start);
  double last = first;
  result.log_likelihoods.push_back(last);
  for (int it = 1; it <= options.max_iterations; ++it) {
    auto [next, current] = step(result.visual);
    result.visual = std::move(next);
    result.log_likelihoods.push_back(current);
    result.iterations = it;
    const double change = (current - last) / std::abs(last);
    if (change < -kLikelihoodSlack) ++result.decreases;
    else if (change <= options.tolerance) {
      result.converged = true;
      break;
    }
    last = current;
  }
  return result;
}

class HmmiEm {
 public:
  // `joint` on [a; v] (it must outlive this object).
  explicit HmmiEm(const JointPrecisions& joint) : joint_(joint) {}

  // The M-step, frame by frame: v̂_t = (Σ_k γ P^vv_k)⁻¹ b_t. With `next`, each frame's linear part of the
  // next E-step's log-joints is written there while the frame's c_tk are in cache.
  RowMatrix m_step(const RowMatrix& gamma, const JointPrecisions::Sentence& s, JointScratch& w, RowMatrix* next = nullptr) const;

  // EM over v̂ from `start` (T×kv) on a prepared sentence; the window's chain where it has one.
  HmmiResult refine(const JointPrecisions::Sentence& s, RowMatrix start, const HmmiOptions& options, const SynthesisWindow& window = {}) const;
  // The same from the audio; `marginal_log_joint` as for JointPrecisions::sentence.
  HmmiResult refine(ConstRowMatrixRef audio, RowMatrix start, const HmmiOptions& options, RowMatrix marginal_log_joint = {}) const;

 private:
  const JointPrecisions& joint_;
};

class MlpgEm {
 public:
  // `joint` on [a; v; Δv] (it must outlive this object).
  explicit MlpgEm(const JointPrecisions& joint);

  int visual_dim() const noexcept { return joint_.observed_dim() / 2; }

  // The MLPG M-step: the v maximising Σ_t Σ_k γ_t(k) log N([a_t; W_t v]; μ_k, U_k), i.e. SPEC §1.5's
  // P̄_t = Σ_k γ D_k⁻¹, b̄_t = Σ_k γ D_k⁻¹ E_tk (D_k⁻¹ = P^yy_k, D_k⁻¹ E_tk = b_t's term) in
  // (Wᵀ P̄ W) v = Wᵀ b̄. A one-hot γ (the Viterbi component) gives lms-mlpg.
  RowMatrix trajectory_step(const RowMatrix& gamma, const JointPrecisions::Sentence& s, JointScratch& w,
                            const Eigen::RowVectorXd* previous) const;

  // lms-mlpg: the trajectory of the given component at each frame (one-hot γ); `s` needs only its
  // `cross` (JointPrecisions::cross_only).
  RowMatrix component_trajectory(const JointPrecisions::Sentence& s, std::span<const int> components_per_frame,
                                 const Eigen::RowVectorXd* previous = nullptr) const;

  // hmmi-mlpg: EM over v (T×K) from `start`, each estimate scored as y = W v.
  HmmiResult refine(const JointPrecisions::Sentence& s, RowMatrix start, const HmmiOptions& options, const SynthesisWindow& window = {}) const;
  HmmiResult refine(ConstRowMatrixRef audio, RowMatrix start, const HmmiOptions& options) const;

  // log p(a, W v | λ) and the posteriors of an estimate v.
  double score(const JointPrecisions::Sentence& s, const RowMatrix& trajectory, const Eigen::RowVectorXd* previous, RowMatrix& gamma,
               JointScratch& w, const Chain& markov) const;

 private:
  const JointPrecisions& joint_;
};

}  // namespace avmap::hmm::detail
