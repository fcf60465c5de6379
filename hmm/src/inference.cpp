// Inference with a trained model, in parallel over sequences: score, decode, posteriors, and the posterior-weighted
// component statistics of given posteriors (baum_welch.hpp).
#include "avmap/hmm/baum_welch.hpp"

#include "avmap/hmm/accumulator.hpp"
#include "avmap/kernels/error.hpp"
#include "e_step.hpp"
#include "reduction.hpp"
#include "statistics.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <array>
#include <span>

namespace avmap::hmm {

using detail::check_data;
using detail::in_arena;

namespace {

// The checks, the emissions and the chain of `model` for `data`, then body(sequences, log_joint, emissions, chain,
// scratch) for every lock-step group of sequences (detail::lockstep_groups) in parallel, with sequence
// sequences[i]'s T×K log p(x_t, m | q_t) in log_joint[i] (score and decode).
template <class Body>
void each_group_log_joint(const GmmHmm& model, const SequenceSet& data, int threads, DensityForm density, const char* who,
                          const Body& body) {
  validate(model, who);
  check_data(model, data, who);
  const Emissions emissions(model, density, who);
  const Chain chain = make_chain(model);
  const auto groups = detail::lockstep_groups(data, 0, data.size());
  in_arena(threads, [&] {
    detail::ThreadScratch scratch;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, groups.size(), 1), [&](const tbb::blocked_range<std::size_t>& range) {
      detail::EStepScratch& w = scratch.local();
      std::array<RowMatrix, kLockstepSequences> log_joint;
      for (std::size_t g = range.begin(); g < range.end(); ++g) {
        const std::vector<Eigen::Index>& sequences = groups[g];
        for (std::size_t i = 0; i < sequences.size(); ++i) {
          log_joint[i].resize(data.length(sequences[i]), model.components());
          emissions.log_joint(data.sequence(sequences[i]), log_joint[i], w.emissions);
        }
        body(std::span<const Eigen::Index>(sequences), std::span<RowMatrix>(log_joint.data(), sequences.size()), emissions, chain, w);
      }
    });
  });
}

}  // namespace

std::vector<double> score(const GmmHmm& model, const SequenceSet& data, int threads, DensityForm density) {
  std::vector<double> result(std::size_t(data.size()));
  // The forward pass of lock-step groups (a sequence's log-likelihood does not depend on its group).
  each_group_log_joint(model, data, threads, density, "score",
                       [&](std::span<const Eigen::Index> sequences, std::span<RowMatrix> log_joint, const Emissions& emissions,
                           const Chain& chain, detail::EStepScratch& w) {
                         std::array<GroupSequence, kLockstepSequences> group;
                         for (std::size_t i = 0; i < sequences.size(); ++i) group[i] = GroupSequence::of(log_joint[i]);
                         forward_log_likelihood(chain, model.mixtures, std::span<GroupSequence>(group.data(), sequences.size()),
                                                w.forward_backward);
                         for (std::size_t i = 0; i < sequences.size(); ++i) {
                           const Eigen::Index s = sequences[i];
                           ForwardBackwardResult r = group[i].result;
                           if (r.underflow) {  // the scaled recursion overwrote the log-joints: again, in the log domain
                             emissions.log_joint(data.sequence(s), log_joint[i], w.emissions);
                             RowMatrix state_posteriors(log_joint[i].rows(), model.states);
                             Eigen::MatrixXd counts = Eigen::MatrixXd::Zero(model.states, model.states);
                             r = reference::forward_backward(chain, model.mixtures, log_joint[i], state_posteriors, counts);
                           }
                           result[std::size_t(s)] = r.log_likelihood;
                         }
                       });
  return result;
}

std::vector<ViterbiPath> decode(const GmmHmm& model, const SequenceSet& data, int threads, DensityForm density) {
  std::vector<ViterbiPath> result(std::size_t(data.size()));
  each_group_log_joint(model, data, threads, density, "decode",
                       [&](std::span<const Eigen::Index> sequences, std::span<RowMatrix> log_joint, const Emissions&, const Chain& chain,
                           detail::EStepScratch&) {
                         std::vector<ViterbiPath> paths = viterbi_group(chain, model.mixtures, log_joint);
                         for (std::size_t i = 0; i < sequences.size(); ++i) result[std::size_t(sequences[i])] = std::move(paths[i]);
                       });
  return result;
}

ComponentStatistics component_statistics(const SequenceSet& data, const RowMatrix& posteriors, CovarianceType type,
                                         double posterior_threshold, int threads) {
  if (posteriors.rows() != data.total_frames())
    fail("component_statistics: {} posterior rows for {} frames", posteriors.rows(), data.total_frames());
  ComponentStatistics stats;
  in_arena(threads, [&] {
    detail::ThreadScratch scratch;
    const std::vector<Eigen::Index> bounds = statistics_blocks(data);
    const Eigen::Index blocks = Eigen::Index(bounds.size()) - 1;
    // A chain-less accumulator per block (N = 0), merged up the fixed tree.
    const AccumulatorShape shape{0, posteriors.cols(), data.dim(), type == CovarianceType::full};
    std::vector<double> all(std::size_t(blocks * shape.size()), 0.0);
    detail::accumulate_blocks(data, detail::whole(data), posteriors, shape, posterior_threshold, nullptr, bounds, 0, blocks, all.data(),
                              [&]() -> detail::StatisticsScratch& { return scratch.local().statistics; });
    const detail::Leaf leaf = [&](Eigen::Index b) {
      OwnedAccumulator node(shape);
      std::copy_n(all.data() + b * shape.size(), shape.size(), node.values.data());
      return node;
    };
    OwnedAccumulator root = detail::local_node(0, blocks, leaf, shape, false);
    stats = root.view().finish();
  });
  return stats;
}

Posteriors posteriors(const GmmHmm& model, const SequenceSet& data, int threads, DensityForm density) {
  validate(model, "posteriors");
  check_data(model, data, "posteriors");
  const Emissions emissions(model, density, "posteriors");
  const Chain chain = make_chain(model);
  Posteriors result;
  in_arena(threads, [&] {
    detail::ThreadScratch scratch;
    detail::compute_log_joint(emissions, data, detail::whole(data), {0}, result.components, scratch);
    const auto outcomes = detail::run_forward_backward(chain, model.mixtures, emissions, data, detail::whole(data), result.components,
                                                       nullptr, nullptr, scratch);
    for (const auto& o : outcomes) result.log_likelihoods.push_back(o.log_likelihood);
  });
  return result;
}

}  // namespace avmap::hmm
