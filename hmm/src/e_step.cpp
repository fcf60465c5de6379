// The E-step's phases 1 and 2 (e_step.hpp).
#include "e_step.hpp"

#include "avmap/kernels/error.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>

namespace avmap::hmm::detail {

void check_data(const GmmHmm& model, const SequenceSet& data, std::string_view who) {
  if (data.dim() != model.dim) fail("{}: data have {} dimensions, the model {}", who, data.dim(), model.dim);
}

void compute_log_joint(const Emissions& emissions, const SequenceSet& data, const SequenceRange& range,
                       const std::vector<Eigen::Index>& starts, RowMatrix& log_joint, ThreadScratch& scratch, bool reuse) {
  const Eigen::Index total = range.frames();
  if (!reuse || log_joint.rows() < total || log_joint.cols() != emissions.components()) log_joint.resize(total, emissions.components());
  std::vector<std::pair<Eigen::Index, Eigen::Index>> tasks;  // (first frame, rows), relative to the range
  for (std::size_t i = 0; i < starts.size(); ++i) {
    const Eigen::Index end = i + 1 < starts.size() ? starts[i + 1] : range.frame_end;
    for (Eigen::Index t = starts[i]; t < end; t += kFrameTask) tasks.emplace_back(t - range.frame_begin, std::min(kFrameTask, end - t));
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tasks.size(), 1), [&](const tbb::blocked_range<std::size_t>& tasks_range) {
    EStepScratch& w = scratch.local();
    for (std::size_t b = tasks_range.begin(); b < tasks_range.end(); ++b) {
      const auto [begin, rows] = tasks[b];
      emissions.log_joint(data.frames().middleRows(range.frame_begin + begin, rows), log_joint.middleRows(begin, rows), w.emissions);
    }
  });
}

std::vector<std::vector<Eigen::Index>> lockstep_groups(const SequenceSet& data, Eigen::Index first, Eigen::Index last) {
  std::vector<Eigen::Index> sequences(std::size_t(last - first));
  for (Eigen::Index s = first; s < last; ++s) sequences[std::size_t(s - first)] = s;
  std::stable_sort(sequences.begin(), sequences.end(), [&](Eigen::Index a, Eigen::Index b) { return data.length(a) > data.length(b); });
  std::vector<std::vector<Eigen::Index>> groups;
  for (std::size_t i = 0; i < sequences.size(); i += kLockstepSequences)
    groups.emplace_back(sequences.begin() + std::ptrdiff_t(i),
                        sequences.begin() + std::ptrdiff_t(std::min(sequences.size(), i + std::size_t(kLockstepSequences))));
  return groups;
}

void forward_backward_group(const Chain& chain, int mixtures, const Emissions& emissions, const SequenceSet& data, const SequenceRange& range,
                            std::span<const Eigen::Index> sequences, RowMatrix& log_joint, std::vector<Eigen::MatrixXd>* transitions,
                            std::vector<Eigen::VectorXd>* initial, std::span<SequenceOutcome> outcomes, EStepScratch& w) {
  const int n = chain.states;
  std::array<GroupSequence, kLockstepSequences> group;
  std::array<Eigen::VectorXd, kLockstepSequences> first;
  const std::size_t count = sequences.size();
  for (std::size_t g = 0; g < count; ++g) {
    const Eigen::Index s = sequences[g];
    GroupSequence& q = group[g];
    q = GroupSequence::of(log_joint.middleRows(data.offset(s) - range.frame_begin, data.length(s)));
    first[g].resize(n);
    q.initial = first[g].data();
    if (transitions) {
      (*transitions)[std::size_t(s)].setZero(n, n);
      q.transition_counts = (*transitions)[std::size_t(s)].data();
    }
  }
  forward_backward(chain, mixtures, std::span<GroupSequence>(group.data(), count), w.forward_backward);
  for (std::size_t g = 0; g < count; ++g) {
    const Eigen::Index s = sequences[g];
    SequenceOutcome& outcome = outcomes[std::size_t(s - range.first)];
    ForwardBackwardResult r = group[g].result;
    if (r.underflow) {
      const Eigen::Index length = data.length(s);
      auto block = log_joint.middleRows(data.offset(s) - range.frame_begin, length);
      RowMap state_posteriors(w.state_posteriors.reserve(std::size_t(length * n)), length, n);
      emissions.log_joint(data.sequence(s), block, w.emissions);
      Eigen::MatrixXd no_counts;
      Eigen::MatrixXd& counts = transitions ? (*transitions)[std::size_t(s)] : no_counts;
      counts.setZero(n, n);
      r = reference::forward_backward(chain, mixtures, block, state_posteriors, counts);
      first[g] = state_posteriors.row(0).transpose();
      outcome.fell_back = true;
    }
    outcome.log_likelihood = r.log_likelihood;
    if (initial) (*initial)[std::size_t(s)] = first[g];
  }
}

std::vector<SequenceOutcome> run_forward_backward(const Chain& chain, int mixtures, const Emissions& emissions,
                                                  const SequenceSet& data, const SequenceRange& range, RowMatrix& log_joint,
                                                  std::vector<Eigen::MatrixXd>* transitions,
                                                  std::vector<Eigen::VectorXd>* initial, ThreadScratch& scratch) {
  std::vector<SequenceOutcome> outcomes(std::size_t(range.last - range.first));
  const auto groups = lockstep_groups(data, range.first, range.last);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, groups.size(), 1), [&](const tbb::blocked_range<std::size_t>& chunk) {
    EStepScratch& w = scratch.local();
    for (std::size_t g = chunk.begin(); g < chunk.end(); ++g)
      forward_backward_group(chain, mixtures, emissions, data, range, groups[g], log_joint, transitions, initial, outcomes, w);
  });
  return outcomes;
}

}  // namespace avmap::hmm::detail
