// The fixed reduction tree over statistics blocks, within and across processes.
#pragma once

#include "avmap/hmm/accumulator.hpp"
#include "avmap/hmm/baum_welch.hpp"

#include <functional>
#include <vector>

namespace avmap::hmm::detail {

// The fixed reduction tree over blocks [0, B): node [l, r) is the merge
// (Accumulator::merge) of [l, mid) and [mid, r), mid = ⌊(l + r)/2⌋, whichever
// rank computes it. A node inside one rank's blocks is computed there without
// communication; any other node by the rank of its first block, which
// receives its right half from the rank of block mid: one message per node
// whose halves lie on two ranks, at most P − 1 of them, at most ⌈log₂ P⌉ on
// any path.
struct ReductionTree {
  Eigen::Index blocks = 0;
  std::vector<Eigen::Index> first_block_of;  // per rank, and the end
  int rank_of(Eigen::Index block) const {
    for (std::size_t p = 0; p + 1 < first_block_of.size(); ++p)
      if (first_block_of[p] <= block && block < first_block_of[p + 1]) return int(p);
    return -1;
  }
  bool local(Eigen::Index l, Eigen::Index r) const { return rank_of(l) == rank_of(r - 1); }
};

// Block b's accumulator (this process holds it).
using Leaf = std::function<OwnedAccumulator(Eigen::Index block)>;

// Node [l, r) from this process's blocks (every block in it is local); the halves in parallel (TBB).
OwnedAccumulator local_node(Eigen::Index l, Eigen::Index r, const Leaf& leaf, const AccumulatorShape& shape, bool centred);

// Node [l, r) on the rank that computes it (an empty accumulator elsewhere). Every rank walks the tree in
// the same post-order, so each send meets its receive and no rank waits on one that is waiting on it.
// `bytes` grows by what this rank sent and received.
OwnedAccumulator reduce_node(Eigen::Index l, Eigen::Index r, const ReductionTree& tree, BlockExchange* exchange, const Leaf& leaf,
                             const AccumulatorShape& shape, bool centred, double& bytes);

}  // namespace avmap::hmm::detail
