// The E-step's phases 1 and 2 (e_step.hpp).
#include "e_step.hpp"

#include "avmap/kernels/error.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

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

std::vector<SequenceOutcome> run_forward_backward(const Chain& chain, int mixtures, const Emissions& emissions,
                                                  const SequenceSet& data, const SequenceRange& range, RowMatrix& log_joint,
                                                  std::vector<Eigen::MatrixXd>* transitions,
                                                  std::vector<Eigen::VectorXd>* initial, ThreadScratch& scratch) {
  const int n = chain.states;
  std::vector<SequenceOutcome> outcomes(std::size_t(range.last - range.first));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(range.first, range.last, 1), [&](const tbb::blocked_range<Eigen::Index>& sequences) {
    EStepScratch& w = scratch.local();
    Eigen::MatrixXd scratch_counts(n, n);
    for (Eigen::Index s = sequences.begin(); s < sequences.end(); ++s) {
      const Eigen::Index length = data.length(s);
      auto block = log_joint.middleRows(data.offset(s) - range.frame_begin, length);
      RowMap state_posteriors(w.state_posteriors.reserve(std::size_t(length * n)), length, n);
      Eigen::MatrixXd& counts = transitions ? (*transitions)[std::size_t(s)] : scratch_counts;
      counts.setZero(n, n);
      ForwardBackwardResult r = forward_backward(chain, mixtures, block, state_posteriors, counts, w.forward_backward);
      SequenceOutcome& outcome = outcomes[std::size_t(s - range.first)];
      if (r.underflow) {
        emissions.log_joint(data.sequence(s), block, w.emissions);
        counts.setZero();
        r = reference::forward_backward(chain, mixtures, block, state_posteriors, counts);
        outcome.fell_back = true;
      }
      outcome.log_likelihood = r.log_likelihood;
      if (initial) (*initial)[std::size_t(s)] = state_posteriors.row(0).transpose();
    }
  });
  return outcomes;
}

}  // namespace avmap::hmm::detail
