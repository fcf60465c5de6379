// Forward-backward and Viterbi for a GMM-HMM on one sequence, given the
// per-frame component log-joints l_t(k) = log c_k + log N(x_t; μ_k, U_k).
#pragma once

#include "avmap/hmm/model.hpp"

#include "avmap/kernels/linalg.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace avmap::hmm {

// The Markov chain of a model in the forms the recursions use.
struct Chain {
  int states = 0;
  Eigen::VectorXd initial;         // π (linear)
  Eigen::MatrixXd transition;      // A (linear), (i, j) = P(j | i)
  Eigen::VectorXd log_initial;     // log π
  RowMatrix log_transition_rows;   // log A, row-major (row = from-state) for the max-plus kernel
  // A and Aᵀ packed for kernels::multiply_packed: a frame's step of a group of sequences is
  // (rows of α̂) · A forward and (rows of u) · Aᵀ backward.
  std::vector<double> packed_transition, packed_transition_transposed;
};
Chain make_chain(const GmmHmm& model);

// The recursions' scratch, one per thread: each buffer named for its one use (G sequences in a
// group, T the longest's frames; a row (t, g) holds sequence g's N values at frame t).
struct ForwardBackwardScratch {
  ScratchBuffer<double> emission;          // T×G×N: the frames' shifted emissions
  ScratchBuffer<double> alpha;             // T×G×N: the scaled forward messages
  ScratchBuffer<double> predicted;         // G×N: the forward pass's prediction of the next frame's state
  ScratchBuffer<double> beta;              // G×N: the normalised backward messages of one frame
  ScratchBuffer<double> next_mass;         // T×G×N: e_{t+1} ∘ β̂_{t+1}
  ScratchBuffer<double> scaled_alpha;      // T×G×N: α̂_t / z_t
  ScratchBuffer<double> backward_product;  // G×N: u_{t+1} Aᵀ
  ScratchBuffer<double> gamma;             // G×N: one frame's state posteriors
  ScratchBuffer<double> counts;            // N×N: one sequence's Σ_t (α̂_t / z_t) u_{t+1}ᵀ
  ScratchBuffer<double> packed_next_mass;  // one sequence's u rows packed for the product
  ScratchBuffer<std::uint32_t> frame_order;  // 0, 1, …, T − 2: the product's frames in order
};

struct ForwardBackwardResult {
  double log_likelihood = 0.0;
  // The scaled recursion hit a frame whose predicted mass vanished in double
  // precision; outputs are invalid, use reference::forward_backward instead.
  bool underflow = false;
};

// Scaled forward-backward (Rabiner 1989 §V-A, eqs. 91–92), with emissions
// shifted in the log domain per frame by the largest log-joint among the
// states the forward pass can reach there, so that nothing underflows or
// overflows on sequences of any length:
//   α̂_t(j) ∝ (Σ_i α̂_{t−1}(i) a_ij) b_j(x_t),  log p(X|λ) = Σ_t (m_t + log s_t).
// In:  log_joint, T×K (K = N·M, component k = j·M + m).
// Out: log_joint ← component posteriors γ_t(j, m); state_posteriors (T×N)
//      ← γ_t(j); transition_counts (N×N) += Σ_t ξ_t(i, j), unless it is empty
//      (0×0: the caller does not want them, and the backward pass skips them).
ForwardBackwardResult forward_backward(const Chain& chain, int mixtures, RowMatrixRef log_joint,
                                       RowMatrixRef state_posteriors, Eigen::Ref<Eigen::MatrixXd> transition_counts,
                                       ForwardBackwardScratch& scratch);

// log p(X | λ) alone: the forward pass of forward_backward. log_joint is
// overwritten with scratch values.
ForwardBackwardResult forward_log_likelihood(const Chain& chain, int mixtures, RowMatrixRef log_joint,
                                             ForwardBackwardScratch& scratch);

// The same recursions for up to kLockstepSequences sequences in lock-step: each frame's N × N
// step of all of them is one matrix product, the rest is each sequence's own in a fixed order, so a
// sequence's results are bit for bit those of forward_backward on it alone, whatever its company.
// Each GroupSequence names its rows (strides in doubles) and, where not null, where its state
// posteriors (frames × N), first-frame posterior γ_0 (N) and transition counts (N × N column-major,
// added to) go; result receives its log-likelihood or underflow.
inline constexpr int kLockstepSequences = 8;
struct GroupSequence {
  double* log_joint = nullptr;  // frames × K: in l_t(k), out γ_t(j, m)
  Eigen::Index log_joint_stride = 0;
  Eigen::Index frames = 0;
  double* state_posteriors = nullptr;
  Eigen::Index state_posteriors_stride = 0;
  double* initial = nullptr;
  double* transition_counts = nullptr;
  ForwardBackwardResult result;
  // A sequence of these log-joint rows, nothing else wanted.
  static GroupSequence of(RowMatrixRef log_joint) {
    GroupSequence s;
    s.log_joint = log_joint.data();
    s.log_joint_stride = log_joint.outerStride();
    s.frames = log_joint.rows();
    return s;
  }
};
void forward_backward(const Chain& chain, int mixtures, std::span<GroupSequence> group, ForwardBackwardScratch& scratch);
void forward_log_likelihood(const Chain& chain, int mixtures, std::span<GroupSequence> group, ForwardBackwardScratch& scratch);

struct ViterbiPath {
  std::vector<std::int32_t> states;      // q_t, T
  std::vector<std::int32_t> components;  // best mixture m of state q_t at frame t, T
  double log_probability = 0.0;          // max_q log p(X, q | λ)
};

// Log-domain Viterbi (Rabiner 1989 eqs. 105a–105b) with the vectorized
// max-plus step; ties go to the lowest state index.
ViterbiPath viterbi(const Chain& chain, int mixtures, ConstRowMatrixRef log_joint);
// The same for a group of sequences in lock-step (any number; kLockstepSequences is what decode runs): at
// each frame the max-plus step of every sequence still running is one kernels::max_plus_rows call, which
// loads each transition row once for several sequences. A max has no rounding, so each path is bit for bit
// what viterbi() gives that sequence alone, whatever the group.
std::vector<ViterbiPath> viterbi_group(const Chain& chain, int mixtures, std::span<const RowMatrix> log_joints);

// The best mixture of `state` among one frame's component log-joints
// (states × mixtures values; ties go to the lowest), as viterbi() reports it.
int best_component(const double* log_joint, int state, int mixtures) noexcept;

// The same recursion one frame at a time, keeping the back-pointers of the
// last `history` frames: viterbi() feeds it every frame and traces back from
// the end; a fixed-lag decoder traces back a lag's worth of frames after each
// (the best path to the best state now; its earlier frames can still change
// until they leave the lag).
class OnlineViterbi {
 public:
  OnlineViterbi(const Chain& chain, int mixtures, Eigen::Index history);
  // One frame's component log-joints (states × mixtures values).
  void push(std::span<const double> log_joint);
  Eigen::Index frames() const noexcept { return frames_; }
  // max_q log p(X, q | λ) over the frames so far, and the state it ends in.
  double best_log_probability() const;
  int best_state() const;
  // The states of the best path now at frames [first, frames()), into
  // `states` (frames() − first values); first ≥ frames() − history.
  void trace(Eigen::Index first, std::span<std::int32_t> states) const;

 private:
  const Chain* chain_;
  int mixtures_;
  Eigen::Index history_, frames_ = 0;
  Eigen::VectorXd delta_, next_, state_log_;
  std::vector<std::int32_t> back_;  // history × states, ring (frame t at t mod history)
};

// Inference over a set of sequences whose per-frame state log-likelihoods
// log b_j(x_t) are given instead of computed from Gaussians (a caller with
// emissions of its own, e.g. a Python subclass overriding
// _compute_log_likelihood): `lengths` cut log_frame (T_total × N) into
// sequences, which run in parallel on `threads` (0: all cores) with their
// sums taken in sequence order, so the result does not depend on the thread
// count. The scaled recursion falls back to the log-domain one where it
// underflows.
struct ChainStatistics {
  std::vector<double> log_likelihoods;  // log p(X_s | λ), per sequence
  RowMatrix posteriors;                 // T_total × N: γ_t(j)
  Eigen::VectorXd initial;              // N: Σ_s γ_0(j)
  Eigen::MatrixXd transitions;          // N × N: Σ_s Σ_t ξ_t(i, j)
};
ChainStatistics chain_statistics(const Chain& chain, std::span<const Eigen::Index> lengths, ConstRowMatrixRef log_frame, int threads = 0);
// The Viterbi path of every sequence on given state log-likelihoods.
std::vector<ViterbiPath> chain_viterbi(const Chain& chain, std::span<const Eigen::Index> lengths, ConstRowMatrixRef log_frame,
                                       int threads = 0);

namespace reference {
// The same contract as hmm::forward_backward, computed entirely in the log
// domain with log-sum-exp (Rabiner 1989 eqs. 19–27): the slow twin the
// scaled recursion is tested against, and its fallback.
ForwardBackwardResult forward_backward(const Chain& chain, int mixtures, RowMatrixRef log_joint,
                                       RowMatrixRef state_posteriors, Eigen::Ref<Eigen::MatrixXd> transition_counts);
}  // namespace reference

}  // namespace avmap::hmm
