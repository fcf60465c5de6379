// The E-step's first two phases (SPEC §5), shared by training and inference:
// the component log-joints of a range of frames, in fixed tasks, and
// forward-backward per sequence; the sequence ranges they work on and the
// scratch each thread keeps between tasks.
#pragma once

#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/hmm/sequences.hpp"
#include "avmap/hmm/threads.hpp"
#include "avmap/hmm/density_bound.hpp"
#include "statistics.hpp"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/task_arena.h>

#include <span>
#include <string_view>
#include <vector>

namespace avmap::hmm::detail {

// What one thread of the E-step keeps between its tasks: each phase's own scratch.
struct EStepScratch {
  EmissionScratch emissions;                // phase 1, and a fallback's recomputation of a sequence's log-joints
  ForwardBackwardScratch forward_backward;  // phase 2
  ScratchBuffer<double> state_posteriors;   // phase 2: one sequence's γ_t(j)
  StatisticsScratch statistics;             // phase 3 (statistics.hpp)
  BoundScratch bound;                       // phase 1 with bounded densities (density_bound.hpp)
};
using ThreadScratch = tbb::enumerable_thread_specific<EStepScratch>;

template <class F>
decltype(auto) in_arena(int threads, F&& body) {
  tbb::task_arena arena(worker_threads(threads));
  return arena.execute(std::forward<F>(body));
}

void check_data(const GmmHmm& model, const SequenceSet& data, std::string_view who);

struct SequenceOutcome {
  double log_likelihood = 0.0;
  bool fell_back = false;  // the scaled recursion underflowed; the log-domain one was used
};

// Frames per log-density task of phase 1.
inline constexpr Eigen::Index kFrameTask = 512;

// Phase 1: log_joint(t − frame_begin, k) = log c_k + log N(x_t; k) for the
// frames of `range`, in tasks of kFrameTask frames counted from each start in
// `starts` (the statistics blocks' first frames, so that a frame is computed
// in the same company whichever process does its block: GEMM rounding can
// depend on a row's place in its panel). With `reuse`, a log_joint with
// more rows is kept (rows beyond the range's are left as they are): the
// waves of one iteration share one buffer.
void compute_log_joint(const Emissions& emissions, const SequenceSet& data, const SequenceRange& range,
                       const std::vector<Eigen::Index>& starts, RowMatrix& log_joint, ThreadScratch& scratch, bool reuse = false);

// Phase 1 with bounded densities (density_bound.hpp), in the same tasks: log_joint as compute_log_joint
// with skipped pairs at −∞, `upper` the upper log-joints, and `distances` (the held set's frames × K) the
// distance bounds carried from one iteration to the next. Returns the pairs computed exactly per start
// (statistics block).
std::vector<Eigen::Index> compute_bounded_log_joint(const DensityBound& bound, const Emissions& exact, const SequenceSet& data,
                                                    const SequenceRange& range, const std::vector<Eigen::Index>& starts,
                                                    DistanceMatrix& distances, RowMatrix& log_joint, RowMatrix& upper,
                                                    ThreadScratch& scratch);

// Each sequence of `range`'s log-likelihood over the upper log-joints (the forward pass; `upper` is
// overwritten), indexed by sequence − range.first; NaN where that recursion underflowed.
std::vector<double> upper_log_likelihoods(const Chain& chain, int mixtures, const SequenceSet& data, const SequenceRange& range,
                                          RowMatrix& upper, ThreadScratch& scratch);

// Phase 2's groups: the sequences [first, last) by length, longest first, in groups of up to
// kLockstepSequences, which forward_backward runs in lock-step (a sequence's results do not depend on
// its group).
std::vector<std::vector<Eigen::Index>> lockstep_groups(const SequenceSet& data, Eigen::Index first, Eigen::Index last);

// Phase 2 for one group of sequences of `range` (log_joint holds the range's frames), on the calling
// thread; outcomes indexed by sequence − range.first. An underflowing sequence takes the log-domain
// recursion on its recomputed log-joints.
void forward_backward_group(const Chain& chain, int mixtures, const Emissions& emissions, const SequenceSet& data, const SequenceRange& range,
                            std::span<const Eigen::Index> sequences, RowMatrix& log_joint, std::vector<Eigen::MatrixXd>* transitions,
                            std::vector<Eigen::VectorXd>* initial, std::span<SequenceOutcome> outcomes, EStepScratch& w);

// Phase 2: forward-backward per sequence of `range`, in lock-step groups; log_joint rows become
// component posteriors. transitions/initial, when given, receive each
// sequence's expected transition counts and first-frame state posterior
// (indexed by sequence number in `data`).
std::vector<SequenceOutcome> run_forward_backward(const Chain& chain, int mixtures, const Emissions& emissions,
                                                  const SequenceSet& data, const SequenceRange& range, RowMatrix& log_joint,
                                                  std::vector<Eigen::MatrixXd>* transitions,
                                                  std::vector<Eigen::VectorXd>* initial, ThreadScratch& scratch);

}  // namespace avmap::hmm::detail
