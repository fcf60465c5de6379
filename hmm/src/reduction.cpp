// The fixed reduction tree (reduction.hpp).
#include "reduction.hpp"

#include <tbb/parallel_invoke.h>

namespace avmap::hmm::detail {

OwnedAccumulator local_node(Eigen::Index l, Eigen::Index r, const Leaf& leaf, const AccumulatorShape& shape, bool centred) {
  if (r - l == 1) return leaf(l);
  const Eigen::Index mid = (l + r) / 2;
  OwnedAccumulator left, right;
  tbb::parallel_invoke([&] { left = local_node(l, mid, leaf, shape, centred); }, [&] { right = local_node(mid, r, leaf, shape, centred); });
  OwnedAccumulator out(shape);
  Accumulator::merge(left.view(), right.view(), out.view(), centred);
  return out;
}

OwnedAccumulator reduce_node(Eigen::Index l, Eigen::Index r, const ReductionTree& tree, BlockExchange* exchange, const Leaf& leaf,
                             const AccumulatorShape& shape, bool centred, double& bytes) {
  const int me = exchange ? exchange->rank() : 0;
  if (!exchange || tree.local(l, r)) return tree.rank_of(l) == me ? local_node(l, r, leaf, shape, centred) : OwnedAccumulator{};
  const Eigen::Index mid = (l + r) / 2;
  OwnedAccumulator left = reduce_node(l, mid, tree, exchange, leaf, shape, centred, bytes);
  OwnedAccumulator right = reduce_node(mid, r, tree, exchange, leaf, shape, centred, bytes);
  const int at = tree.rank_of(l), from = tree.rank_of(mid);
  if (from != at) {
    if (me == from) exchange->send(at, right.values);
    if (me == at) {
      right = OwnedAccumulator(shape);
      exchange->receive(from, right.values);
    }
    if (me == from || me == at) bytes += double(shape.size()) * sizeof(double);
  }
  if (me != at) return {};
  OwnedAccumulator out(shape);
  Accumulator::merge(left.view(), right.view(), out.view(), centred);
  return out;
}

}  // namespace avmap::hmm::detail
