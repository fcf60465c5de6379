// Forward-backward and Viterbi over sequences of given state log-likelihoods (forward_backward.hpp).
#include "avmap/hmm/forward_backward.hpp"

#include "avmap/hmm/threads.hpp"
#include "avmap/kernels/error.hpp"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <numeric>

namespace avmap::hmm {
namespace {

std::vector<Eigen::Index> sequence_offsets(const Chain& chain, std::span<const Eigen::Index> lengths, ConstRowMatrixRef log_frame,
                                           std::string_view who) {
  if (log_frame.cols() != chain.states) fail("{}: {} columns of log-likelihoods for {} states", who, log_frame.cols(), chain.states);
  std::vector<Eigen::Index> offsets = {0};
  for (const Eigen::Index l : lengths) {
    if (l < 1) fail("{}: a sequence of {} frames", who, l);
    offsets.push_back(offsets.back() + l);
  }
  if (offsets.back() != log_frame.rows()) fail("{}: the lengths sum to {}, the log-likelihoods have {} frames", who, offsets.back(), log_frame.rows());
  if (log_frame.hasNaN()) fail("{}: a log-likelihood is NaN", who);
  return offsets;
}

}  // namespace

ChainStatistics chain_statistics(const Chain& chain, std::span<const Eigen::Index> lengths, ConstRowMatrixRef log_frame, int threads) {
  const auto offsets = sequence_offsets(chain, lengths, log_frame, "forward-backward");
  const int n = chain.states;
  const auto count = lengths.size();
  ChainStatistics out;
  out.log_likelihoods.resize(count);
  out.posteriors = log_frame;  // overwritten by the posteriors, sequence by sequence
  std::vector<Eigen::MatrixXd> transitions(count, Eigen::MatrixXd::Zero(n, n));
  tbb::task_arena(worker_threads(threads, "forward-backward")).execute([&] {
    tbb::parallel_for(std::size_t(0), count, [&](std::size_t s) {
      ForwardBackwardScratch scratch;
      auto block = out.posteriors.middleRows(offsets[s], lengths[s]);
      const RowMatrix given = block;
      RowMatrix states(lengths[s], n);
      ForwardBackwardResult r = forward_backward(chain, 1, block, states, transitions[s], scratch);
      if (r.underflow) {
        block = given;
        transitions[s].setZero();
        r = reference::forward_backward(chain, 1, block, states, transitions[s]);
      }
      if (!std::isfinite(r.log_likelihood)) fail("forward-backward: sequence {} has zero likelihood under the model", s);
      out.log_likelihoods[s] = r.log_likelihood;
      block = states;
    });
  });
  out.initial = Eigen::VectorXd::Zero(n);
  out.transitions = Eigen::MatrixXd::Zero(n, n);
  for (std::size_t s = 0; s < count; ++s) {
    out.initial += out.posteriors.row(offsets[s]).transpose();
    out.transitions += transitions[s];
  }
  return out;
}

std::vector<ViterbiPath> chain_viterbi(const Chain& chain, std::span<const Eigen::Index> lengths, ConstRowMatrixRef log_frame,
                                       int threads) {
  const auto offsets = sequence_offsets(chain, lengths, log_frame, "viterbi");
  std::vector<ViterbiPath> paths(lengths.size());
  tbb::task_arena(worker_threads(threads, "viterbi")).execute([&] {
    tbb::parallel_for(std::size_t(0), lengths.size(), [&](std::size_t s) {
      paths[s] = viterbi(chain, 1, log_frame.middleRows(offsets[s], lengths[s]));
    });
  });
  return paths;
}

}  // namespace avmap::hmm
