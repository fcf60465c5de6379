// The E-step's phases 1 and 2 (e_step.hpp).
#include "e_step.hpp"

#include "avmap/kernels/error.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <limits>

namespace avmap::hmm::detail {

void check_data(const GmmHmm& model, const SequenceSet& data, std::string_view who) {
  if (data.dim() != model.dim) fail("{}: data have {} dimensions, the model {}", who, data.dim(), model.dim);
}

namespace {

// Phase 1's tasks: (first frame relative to the range, rows, start), kFrameTask frames counted from each start.
struct FrameTask {
  Eigen::Index begin, rows;
  std::size_t start;
};
std::vector<FrameTask> frame_tasks(const SequenceRange& range, const std::vector<Eigen::Index>& starts) {
  std::vector<FrameTask> tasks;
  for (std::size_t i = 0; i < starts.size(); ++i) {
    const Eigen::Index end = i + 1 < starts.size() ? starts[i + 1] : range.frame_end;
    for (Eigen::Index t = starts[i]; t < end; t += kFrameTask) tasks.push_back({t - range.frame_begin, std::min(kFrameTask, end - t), i});
  }
  return tasks;
}

void fit_rows(RowMatrix& matrix, const SequenceRange& range, Eigen::Index columns, bool reuse) {
  if (!reuse || matrix.rows() < range.frames() || matrix.cols() != columns) matrix.resize(range.frames(), columns);
}

}  // namespace

void compute_log_joint(const Emissions& emissions, const SequenceSet& data, const SequenceRange& range,
                       const std::vector<Eigen::Index>& starts, RowMatrix& log_joint, ThreadScratch& scratch, bool reuse) {
  fit_rows(log_joint, range, emissions.components(), reuse);
  const std::vector<FrameTask> tasks = frame_tasks(range, starts);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tasks.size(), 1), [&](const tbb::blocked_range<std::size_t>& tasks_range) {
    EStepScratch& w = scratch.local();
    for (std::size_t b = tasks_range.begin(); b < tasks_range.end(); ++b) {
      const FrameTask& task = tasks[b];
      emissions.log_joint(data.frames().middleRows(range.frame_begin + task.begin, task.rows), log_joint.middleRows(task.begin, task.rows),
                          w.emissions);
    }
  });
}

std::vector<Eigen::Index> compute_bounded_log_joint(const DensityBound& bound, const Emissions& exact, const SequenceSet& data,
                                                    const SequenceRange& range, const std::vector<Eigen::Index>& starts,
                                                    DistanceMatrix& distances, RowMatrix& log_joint, RowMatrix& upper,
                                                    ThreadScratch& scratch) {
  fit_rows(log_joint, range, bound.components(), true);
  fit_rows(upper, range, bound.components(), true);
  const std::vector<FrameTask> tasks = frame_tasks(range, starts);
  std::vector<Eigen::Index> computed(tasks.size(), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tasks.size(), 1), [&](const tbb::blocked_range<std::size_t>& tasks_range) {
    EStepScratch& w = scratch.local();
    for (std::size_t b = tasks_range.begin(); b < tasks_range.end(); ++b) {
      const FrameTask& task = tasks[b];
      computed[b] = bound.log_joint(exact, data.frames().middleRows(range.frame_begin + task.begin, task.rows),
                                    distances.middleRows(range.frame_begin + task.begin, task.rows), log_joint.middleRows(task.begin, task.rows),
                                    upper.middleRows(task.begin, task.rows), w.bound);
    }
  });
  std::vector<Eigen::Index> per_start(starts.size(), 0);
  for (std::size_t b = 0; b < tasks.size(); ++b) per_start[tasks[b].start] += computed[b];
  return per_start;
}

std::vector<double> upper_log_likelihoods(const Chain& chain, int mixtures, const SequenceSet& data, const SequenceRange& range,
                                          RowMatrix& upper, ThreadScratch& scratch) {
  std::vector<double> out(std::size_t(range.last - range.first));
  const auto groups = lockstep_groups(data, range.first, range.last);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, groups.size(), 1), [&](const tbb::blocked_range<std::size_t>& chunk) {
    EStepScratch& w = scratch.local();
    for (std::size_t g = chunk.begin(); g < chunk.end(); ++g) {
      std::array<GroupSequence, kLockstepSequences> group;
      const std::vector<Eigen::Index>& members = groups[g];
      for (std::size_t i = 0; i < members.size(); ++i)
        group[i] = GroupSequence::of(upper.middleRows(data.offset(members[i]) - range.frame_begin, data.length(members[i])));
      forward_log_likelihood(chain, mixtures, std::span<GroupSequence>(group.data(), members.size()), w.forward_backward);
      for (std::size_t i = 0; i < members.size(); ++i)
        out[std::size_t(members[i] - range.first)] =
            group[i].result.underflow ? std::numeric_limits<double>::quiet_NaN() : group[i].result.log_likelihood;
    }
  });
  return out;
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
