// The E-step's third phase (SPEC §5): per statistics block, each component's
// occupancy, mean and second-moment sums over the frames its posterior keeps,
// in two forms (the exact, gathered one and the feature form of small full
// covariances), written into the block's accumulator (accumulator.hpp).
#pragma once

#include "avmap/hmm/accumulator.hpp"
#include "blocks.hpp"

#include <functional>

namespace avmap::hmm::detail {

// What phase 3 keeps between its tasks, one per thread: each buffer named for its one use.
struct StatisticsScratch {
  ScratchBuffer<Eigen::Index> indices;    // exact form: each component's kept frames
  ScratchBuffer<double> gathered_weights; // exact form: their posteriors
  ScratchBuffer<double> gathered;         // exact form: the kept frames, gathered (then centred and weighted)
  ScratchBuffer<double> features;         // feature form: a panel of Φ_t = [1, x', x'x'ᵀ]
  ScratchBuffer<double> packed_features;  // feature form: the panel packed for kernels::multiply_packed_selected
  ScratchBuffer<double> kept_posteriors;  // feature form: the panel's kept posteriors, a run of components at a time
  ScratchBuffer<double> feature_moments;  // feature form: Σ γ Φ of a group of components
};

// Phase 3 for the blocks [first_block, last_block) of `range` (posteriors: the frames of `range`, frame-major,
// T × K): each block's component statistics into its accumulator, block b at out + (b − first_block) ·
// shape.size() (the chain's parts are the caller's). Full covariances of d ≤ 24 take the feature form, the
// others the exact form; second moments about each component's kept mean, or about `centers` when given. The
// tasks (block, group of components) list their frames in frame order, so the result does not depend on how
// they are spread over threads; `scratch` gives the calling thread's.
void accumulate_blocks(const SequenceSet& data, const SequenceRange& range, const RowMatrix& posteriors, const AccumulatorShape& shape,
                       double threshold, const Eigen::MatrixXd* centers, const std::vector<Eigen::Index>& bounds,
                       Eigen::Index first_block, Eigen::Index last_block, double* out,
                       const std::function<StatisticsScratch&()>& scratch);

}  // namespace avmap::hmm::detail
