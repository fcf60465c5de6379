#include "avmap/hmm/baum_welch.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/simd.hpp"
#include "avmap/hmm/initialize.hpp"
#include "avmap/hmm/threads.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/task_arena.h>

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <limits>

#include <unistd.h>

namespace avmap::hmm {
namespace {

constexpr Eigen::Index kFrameTask = 512;  // frames per log-density task
enum TrainingSlot : std::size_t { kStatePosteriors = 8, kGathered = 9, kGatheredWeights = 10 };

using Workspaces = tbb::enumerable_thread_specific<Workspace>;

template <class F>
decltype(auto) in_arena(int threads, F&& body) {
  tbb::task_arena arena(worker_threads(threads));
  return arena.execute(std::forward<F>(body));
}

void check_data(const GmmHmm& model, const SequenceSet& data, std::string_view who) {
  if (data.dim() != model.dim) fail("{}: data have {} dimensions, the model {}", who, data.dim(), model.dim);
}

// The sequences [first, last) of `data` and their frames [frame_begin, frame_end).
struct SequenceRange {
  Eigen::Index first = 0, last = 0;
  Eigen::Index frame_begin = 0, frame_end = 0;
  Eigen::Index frames() const { return frame_end - frame_begin; }
};

SequenceRange whole(const SequenceSet& data) { return {0, data.size(), 0, data.total_frames()}; }

SequenceRange sequences_of_blocks(const SequenceSet& data, const std::vector<Eigen::Index>& bounds, Eigen::Index first_block,
                                  Eigen::Index last_block) {
  SequenceRange r;
  r.first = bounds[std::size_t(first_block)];
  r.last = bounds[std::size_t(last_block)];
  r.frame_begin = r.first < data.size() ? data.offset(r.first) : data.total_frames();
  r.frame_end = r.last < data.size() ? data.offset(r.last) : data.total_frames();
  return r;
}

// Phase 1: log_joint(t − frame_begin, k) = log c_k + log N(x_t; k) for the
// frames of `range`, in tasks of kFrameTask frames counted from each start in
// `starts` (the statistics blocks' first frames, so that a frame is computed
// in the same company whichever process does its block: GEMM rounding can
// depend on a row's place in its panel). With `reuse`, a log_joint with
// more rows is kept (rows beyond the range's are left as they are): the
// waves of one iteration share one buffer.
void compute_log_joint(const Emissions& emissions, const SequenceSet& data, const SequenceRange& range,
                       const std::vector<Eigen::Index>& starts, RowMatrix& log_joint, Workspaces& workspaces, bool reuse = false) {
  const Eigen::Index total = range.frames();
  if (!reuse || log_joint.rows() < total || log_joint.cols() != emissions.components()) log_joint.resize(total, emissions.components());
  std::vector<std::pair<Eigen::Index, Eigen::Index>> tasks;  // (first frame, rows), relative to the range
  for (std::size_t i = 0; i < starts.size(); ++i) {
    const Eigen::Index end = i + 1 < starts.size() ? starts[i + 1] : range.frame_end;
    for (Eigen::Index t = starts[i]; t < end; t += kFrameTask) tasks.emplace_back(t - range.frame_begin, std::min(kFrameTask, end - t));
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tasks.size(), 1), [&](const tbb::blocked_range<std::size_t>& tasks_range) {
    Workspace& w = workspaces.local();
    for (std::size_t b = tasks_range.begin(); b < tasks_range.end(); ++b) {
      const auto [begin, rows] = tasks[b];
      emissions.log_joint(data.frames().middleRows(range.frame_begin + begin, rows), log_joint.middleRows(begin, rows), w);
    }
  });
}

struct SequenceOutcome {
  double log_likelihood = 0.0;
  bool fell_back = false;
};

// Phase 2: forward-backward per sequence of `range`; log_joint rows become
// component posteriors. transitions/initial, when given, receive each
// sequence's expected transition counts and first-frame state posterior
// (indexed by sequence number in `data`).
std::vector<SequenceOutcome> run_forward_backward(const Chain& chain, int mixtures, const Emissions& emissions,
                                                  const SequenceSet& data, const SequenceRange& range, RowMatrix& log_joint,
                                                  std::vector<Eigen::MatrixXd>* transitions,
                                                  std::vector<Eigen::VectorXd>* initial, Workspaces& workspaces) {
  const int n = chain.states;
  std::vector<SequenceOutcome> outcomes(std::size_t(range.last - range.first));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(range.first, range.last, 1), [&](const tbb::blocked_range<Eigen::Index>& sequences) {
    Workspace& w = workspaces.local();
    Eigen::MatrixXd scratch_counts(n, n);
    for (Eigen::Index s = sequences.begin(); s < sequences.end(); ++s) {
      const Eigen::Index length = data.length(s);
      auto block = log_joint.middleRows(data.offset(s) - range.frame_begin, length);
      RowMap state_posteriors(w.reserve(std::size_t(length * n), kStatePosteriors), length, n);
      Eigen::MatrixXd& counts = transitions ? (*transitions)[std::size_t(s)] : scratch_counts;
      counts.setZero(n, n);
      ForwardBackwardResult r = forward_backward(chain, mixtures, block, state_posteriors, counts, w);
      SequenceOutcome& outcome = outcomes[std::size_t(s - range.first)];
      if (r.underflow) {
        emissions.log_joint(data.sequence(s), block, w);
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

// One statistics block's sums, as a flat vector (so that processes can share
// them): [log-likelihood, S fell-back flags, transitions N×N (row-major),
// first-frame posteriors N, occupancy K, kept mass K, kept pairs K,
// Σγx K×d, second moments K×m], m = d(d+1)/2 (the lower triangle, by
// columns) for full covariances and d for diagonal ones. The second moments
// are about the block's own mean, or about `centers` when given.
struct BlockLayout {
  Eigen::Index n = 0, k = 0, d = 0, moments = 0, sequences = 0;
  BlockLayout(const GmmHmm& model, Eigen::Index sequences_in_block)
      : n(model.states), k(model.components()), d(model.dim),
        moments(model.covariance == CovarianceType::full ? model.dim * (model.dim + 1) / 2 : model.dim),
        sequences(sequences_in_block) {}
  BlockLayout(Eigen::Index components, Eigen::Index dim, CovarianceType type, Eigen::Index sequences_in_block)
      : n(0), k(components), d(dim), moments(type == CovarianceType::full ? dim * (dim + 1) / 2 : dim), sequences(sequences_in_block) {}
  Eigen::Index fell_back() const { return 1; }
  Eigen::Index transitions() const { return 1 + sequences; }
  Eigen::Index initial() const { return transitions() + n * n; }
  Eigen::Index occupancy() const { return initial() + n; }
  Eigen::Index mass() const { return occupancy() + k; }
  Eigen::Index kept() const { return mass() + k; }
  Eigen::Index sums() const { return kept() + k; }
  Eigen::Index second() const { return sums() + k * d; }
  Eigen::Index size() const { return second() + k * moments; }
};

// Phase 3, the exact form, for components [k0, k0 + ks) (ks ≤ kMaxSparseChunk)
// of one block: each component's kept frames gathered in frame order, Σγx,
// then ZᵀZ of the rows √γ_t (x_t − c) about the centre c (the kept frames'
// own mean unless `centers`): two passes within the block.
constexpr Eigen::Index kMaxSparseChunk = 8;

struct BlockTask {
  const SequenceSet& data;
  const RowMatrix& posteriors;
  const SequenceRange& range;
  const SequenceRange block;
  const BlockLayout& layout;
  double* stats;
  double threshold;
  const Eigen::MatrixXd* centers;
  bool full;
};

void sparse_statistics(const BlockTask& task, Eigen::Index k0, Eigen::Index ks, Workspace& w) {
  const Eigen::Index d = task.data.dim();
  const Eigen::Index t0 = task.block.frame_begin - task.range.frame_begin, total = task.block.frames();
  const BlockLayout& layout = task.layout;
  double* stats = task.stats;
  const double* frames = task.data.frames().data();
  // Kept frames and weights of component k0 + j at [j·T, j·T + count_j).
  Eigen::Index* index = w.reserve_indices(std::size_t(ks * total));
  double* weight = w.reserve(std::size_t(ks * total), kGatheredWeights);
  Eigen::Index count[kMaxSparseChunk] = {};
  double occupancy[kMaxSparseChunk] = {};
  for (Eigen::Index t = 0; t < total; ++t) {
    const double* g = task.posteriors.row(t0 + t).data() + k0;
    for (Eigen::Index j = 0; j < ks; ++j) {
      occupancy[j] += g[j];
      if (g[j] > task.threshold) {
        index[j * total + count[j]] = task.block.frame_begin + t;
        weight[j * total + count[j]++] = g[j];
      }
    }
  }
  for (Eigen::Index j = 0; j < ks; ++j) {
    const Eigen::Index k = k0 + j;
    const Eigen::Index n = count[j];
    stats[layout.occupancy() + k] = occupancy[j];
    stats[layout.kept() + k] = double(n);
    Eigen::Map<Eigen::VectorXd> sum(stats + layout.sums() + k * d, d);
    Eigen::Map<Eigen::VectorXd> second(stats + layout.second() + k * layout.moments, layout.moments);
    const Eigen::Map<const Eigen::VectorXd> weights(weight + j * total, n);
    const double mass = weights.sum();
    stats[layout.mass() + k] = mass;
    if (!(mass > 0.0)) {
      sum.setZero();
      second.setZero();
      continue;
    }
    // Gather the kept frames; Σγx in frame order.
    RowMap x(w.reserve(std::size_t(std::max<Eigen::Index>(n, 1) * d), kGathered), n, d);
    const Eigen::Index* rows = index + j * total;
    for (Eigen::Index r = 0; r < n; ++r)
      std::memcpy(x.row(r).data(), frames + rows[r] * d, sizeof(double) * std::size_t(d));
    sum = x.transpose() * weights;
    const Eigen::RowVectorXd center =
        task.centers ? Eigen::RowVectorXd(task.centers->col(k).transpose()) : Eigen::RowVectorXd(sum.transpose() / mass);
    // Rows √γ_t (x_t − c): the second moment about the centre (two-pass within the block).
    x.rowwise() -= center;
    x.array().colwise() *= weights.array().sqrt();
    if (task.full) {
      // ZᵀZ as a rank update of the column-major view of Z (d × n); its lower triangle, by columns.
      Eigen::MatrixXd u = Eigen::MatrixXd::Zero(d, d);
      u.selfadjointView<Eigen::Lower>().rankUpdate(Eigen::Map<const Eigen::MatrixXd>(x.data(), d, n));
      Eigen::Index at = 0;
      for (Eigen::Index col = 0; col < d; ++col, at += d - col + 1) second.segment(at, d - col) = u.col(col).tail(d - col);
    } else {
      second = x.colwise().squaredNorm().transpose();
    }
  }
}

// Phase 3, the feature form, for full covariances of small d: with
// Φ_t = [1, x'_t, x'_i x'_j for i ≤ j] of x' = x − s (s the block's plain
// frame mean), the sums m, Σγx' and Σγx'x'ᵀ of a component are one sum
// Σ γ_t Φ_t over its kept frames, and for a panel of frames those sums of all
// the group's components are one product Gᵀ Φ, G the panel's posteriors with
// the ones not kept (γ ≤ threshold) set to 0: kernels::multiply_packed_selected
// over the panel of Φ packed, for runs of 8 components over the frames where
// one of the run is kept (a state's components share their frames, so the
// product does about the kept pairs' flops, at the product's rate).
// The second moment about the component's centre follows as
// Σγx'x'ᵀ − m μ'μ'ᵀ (or with the given centre). That difference cancels
// digits when a component lies far from s for its spread: a component whose
// second moment keeps less than 1/kFeatureMaxCancellation of its raw moment
// on some coordinate is computed again by the exact form.
constexpr Eigen::Index kFeaturePanelBytes = 128 * 1024;  // a panel of Φ (96–128 KiB measured best at d = 14)
constexpr Eigen::Index kFeatureGroup = 512;              // components per task
constexpr double kFeatureMaxCancellation = 1e3;
constexpr Eigen::Index kFeatureTile = 8;                 // components sharing a list of frames
enum FeatureSlot : std::size_t { kFeatures = 0, kFeatureWeights = 1, kFeaturePacked = 2, kFeatureMoments = kStatePosteriors };

void feature_statistics(const BlockTask& task, const Eigen::VectorXd& shift, Eigen::Index k0, Eigen::Index ks, Workspace& w) {
  const Eigen::Index d = task.data.dim();
  const Eigen::Index m = task.layout.moments;
  const Eigen::Index features = 1 + d + m;
  const Eigen::Index t0 = task.block.frame_begin - task.range.frame_begin, total = task.block.frames();
  const BlockLayout& layout = task.layout;
  double* stats = task.stats;
  const Eigen::Index panel = std::clamp<Eigen::Index>(kFeaturePanelBytes / (8 * features), 8, 256);
  RowMap moments(w.reserve(std::size_t(ks * features), kFeatureMoments), ks, features);
  double* phi_memory = w.reserve(std::size_t(panel * features), kFeatures);
  double* packed = w.reserve(kernels::packed_size(std::size_t(panel), std::size_t(features)), kFeaturePacked);
  const Eigen::Index runs = (ks + kFeatureTile - 1) / kFeatureTile;
  // G, a run of kFeatureTile columns at a time (the last run's rows as wide as the others).
  double* kept_posteriors = w.reserve(std::size_t(panel * runs * kFeatureTile), kFeatureWeights);
  moments.setZero();
  Eigen::ArrayXd occupancy = Eigen::ArrayXd::Zero(ks);
  std::vector<Eigen::Index> kept(static_cast<std::size_t>(ks), 0);
  std::vector<std::uint32_t> selected(static_cast<std::size_t>(panel * runs));
  std::vector<std::size_t> frames_of_run(static_cast<std::size_t>(runs));
  static_assert(RowMatrix::IsRowMajor);
  for (Eigen::Index p0 = 0; p0 < total; p0 += panel) {
    const Eigen::Index rows = std::min(panel, total - p0);
    for (Eigen::Index t = 0; t < rows; ++t) {
      const double* x = task.data.frames().row(task.block.frame_begin + p0 + t).data();
      double* f = phi_memory + t * features;
      *f++ = 1.0;
      for (Eigen::Index i = 0; i < d; ++i) f[i] = x[i] - shift(i);
      const double* centred = f;
      f += d;
      for (Eigen::Index i = 0; i < d; ++i) {
        const double xi = centred[i];
        for (Eigen::Index j = i; j < d; ++j) *f++ = xi * centred[j];
      }
    }
    // For each run of kFeatureTile components (a state's mixture components, where M = 8), the frames
    // where one of them is kept and those frames' kept posteriors (the others 0): its columns of G without
    // the frames where all of the run's posteriors are 0; and the occupancies, Σ γ.
    const double* panel_posteriors = task.posteriors.row(t0 + p0).data() + k0;
    const Eigen::Index stride = task.posteriors.cols();
    kernels::pack_panels(phi_memory, std::size_t(features), std::size_t(rows), std::size_t(features), packed);
    // One pass over the panel's posteriors, a frame's row at a time (the rows are far apart; read along them).
    // Run q's part of G at kept_posteriors + q·kFeatureTile·rows (a selected frame's kFeatureTile posteriors
    // at a time: the vector the pass reads, written out whole), its frames at selected + q·rows.
    std::fill(frames_of_run.begin(), frames_of_run.end(), std::size_t(0));
    for (Eigen::Index t = 0; t < rows; ++t) {
      const double* g = panel_posteriors + t * stride;
      for (Eigen::Index j = 0; j < ks; ++j) {
        occupancy(j) += g[j];
        kept[std::size_t(j)] += g[j] > task.threshold ? 1 : 0;
      }
      const auto add_frame = [&](Eigen::Index q, auto count) {
        const Eigen::Index j0 = q * kFeatureTile;
        std::size_t& n = frames_of_run[std::size_t(q)];
        double* frame = kept_posteriors + j0 * rows + Eigen::Index(n) * kFeatureTile;
        int any = 0;
        for (Eigen::Index j = 0; j < Eigen::Index(count); ++j) {
          const double value = g[j0 + j];
          const bool keep = value > task.threshold;
          frame[j] = keep ? value : 0.0;
          any |= keep ? 1 : 0;
        }
        selected[std::size_t(q * rows) + n] = std::uint32_t(t);
        n += std::size_t(any);
      };
      Eigen::Index q = 0;
      for (; (q + 1) * kFeatureTile <= ks; ++q) add_frame(q, std::integral_constant<Eigen::Index, kFeatureTile>{});
      if (q * kFeatureTile < ks) add_frame(q, ks - q * kFeatureTile);
    }
    for (Eigen::Index j0 = 0; j0 < ks; j0 += kFeatureTile) {
      const Eigen::Index q = j0 / kFeatureTile, tile = std::min(kFeatureTile, ks - j0);
      const std::size_t n = frames_of_run[std::size_t(q)];
      if (n == 0) continue;
      kernels::multiply_packed_selected(kept_posteriors + j0 * rows, std::size_t(kFeatureTile), std::size_t(tile),
                                        {selected.data() + q * rows, n}, packed,
                                        std::size_t(rows), std::size_t(features), moments.row(j0).data(),
                                        std::size_t(features), true);
    }
  }
  for (Eigen::Index j = 0; j < ks; ++j) {
    const Eigen::Index k = k0 + j;
    const double mass = moments(j, 0);
    stats[layout.occupancy() + k] = occupancy(j);
    stats[layout.kept() + k] = double(kept[std::size_t(j)]);
    stats[layout.mass() + k] = mass;
    Eigen::Map<Eigen::VectorXd> sum(stats + layout.sums() + k * d, d);
    Eigen::Map<Eigen::VectorXd> second(stats + layout.second() + k * m, m);
    if (!(mass > 0.0)) {
      sum.setZero();
      second.setZero();
      continue;
    }
    const Eigen::VectorXd shifted = moments.row(j).segment(1, d).transpose();  // Σγ(x − s)
    sum = shifted + mass * shift;
    // The centre relative to the shift, b = c − s: M = Σγx'x'ᵀ − a bᵀ − b aᵀ + m b bᵀ, a = Σγx'.
    const Eigen::VectorXd offset = task.centers ? Eigen::VectorXd(task.centers->col(k) - shift) : Eigen::VectorXd(shifted / mass);
    const double* raw = moments.row(j).data() + 1 + d;
    bool cancelled = false;
    Eigen::Index at = 0;
    for (Eigen::Index i = 0; i < d; ++i)
      for (Eigen::Index l = i; l < d; ++l, ++at) {
        const double value = raw[at] - shifted(i) * offset(l) - offset(i) * shifted(l) + mass * offset(i) * offset(l);
        second(at) = value;
        if (l == i && !(value * kFeatureMaxCancellation > raw[at])) cancelled = true;
      }
    if (cancelled) sparse_statistics(task, k, 1, w);
  }
}

// Phase 3 for the blocks of `range`: each block's component statistics into
// its slice of `out` (block b at offsets[b] − offsets[first_block]).
// posteriors holds the frames of `range` (frame-major). Full covariances of
// d ≤ kFeatureMaxDim take the feature form, the others the exact form. Tasks
// are (block, group of components): groups of up to 8 (one cache line of a
// posterior row) in the exact form, kFeatureGroup in the feature form; each
// lists its frames in frame order, so that the result does not depend on how
// tasks are spread over threads.
constexpr Eigen::Index kFeatureMaxDim = 24;  // at d = 40 the exact form is faster (bench_hmm N = 48, M = 8: 85 against 105–135 ms)

void accumulate_blocks(const SequenceSet& data, const SequenceRange& range, const RowMatrix& posteriors, CovarianceType type,
                       double threshold, const Eigen::MatrixXd* centers, const std::vector<Eigen::Index>& bounds,
                       Eigen::Index first_block, Eigen::Index last_block, const std::vector<BlockLayout>& layouts,
                       const std::vector<std::size_t>& offsets, double* out, Workspaces& workspaces) {
  const Eigen::Index k_count = posteriors.cols();
  const Eigen::Index d = data.dim();
  const bool full = type == CovarianceType::full;
  const Eigen::Index blocks = last_block - first_block;
  const bool features = full && d <= kFeatureMaxDim;
  // The feature form's shift per block: its plain frame mean.
  std::vector<Eigen::VectorXd> shifts(static_cast<std::size_t>(blocks));
  if (features)
    for (Eigen::Index i = 0; i < blocks; ++i) {
      const SequenceRange block = sequences_of_blocks(data, bounds, first_block + i, first_block + i + 1);
      shifts[std::size_t(i)] = block.frames() > 0
                                   ? Eigen::VectorXd(data.frames().middleRows(block.frame_begin, block.frames()).colwise().mean().transpose())
                                   : Eigen::VectorXd::Zero(d);
    }
  const Eigen::Index group = features ? kFeatureGroup : std::clamp<Eigen::Index>(k_count / 8, 1, kMaxSparseChunk);
  std::vector<std::array<Eigen::Index, 3>> tasks;  // (block, first component, components)
  for (Eigen::Index b = first_block; b < last_block; ++b)
    for (Eigen::Index k0 = 0; k0 < k_count; k0 += group) tasks.push_back({b, k0, std::min(group, k_count - k0)});
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tasks.size(), 1), [&](const tbb::blocked_range<std::size_t>& range_of_tasks) {
    Workspace& w = workspaces.local();
    for (std::size_t i = range_of_tasks.begin(); i < range_of_tasks.end(); ++i) {
      const auto [b, k0, ks] = tasks[i];
      const BlockTask task{data, posteriors, range, sequences_of_blocks(data, bounds, b, b + 1), layouts[std::size_t(b)],
                           out + (offsets[std::size_t(b)] - offsets[std::size_t(first_block)]), threshold, centers, full};
      if (features) feature_statistics(task, shifts[std::size_t(b - first_block)], k0, ks, w);
      else sparse_statistics(task, k0, ks, w);
    }
  });
}

// A node of the reduction tree: the statistics of a run of blocks, the same
// size for every run: `head` plain sums (in training: the log-likelihood, the
// number of sequences that fell back to the log-domain recursion, the
// transition counts N×N and the initial counts N), then the component part
// as in a block (occupancy K, kept mass K, kept pairs K, Σγx K×d, second
// moments K×m).
struct Moments {
  Eigen::Index head = 0, k = 0, d = 0, m = 0;
  bool full = true;
  Eigen::Index occupancy() const { return head; }
  Eigen::Index mass() const { return head + k; }
  Eigen::Index kept() const { return head + 2 * k; }
  Eigen::Index sums() const { return head + 3 * k; }
  Eigen::Index second() const { return head + 3 * k + k * d; }
  Eigen::Index size() const { return head + 3 * k + k * d + k * m; }
};

// The leaf of block b: its node.
std::vector<double> block_node(const double* block, const BlockLayout& layout, const Moments& s) {
  std::vector<double> node(std::size_t(s.size()));
  if (s.head > 0) {
    node[0] = block[0];
    for (Eigen::Index i = 0; i < layout.sequences; ++i) node[1] += block[layout.fell_back() + i];
    std::copy(block + layout.transitions(), block + layout.occupancy(), node.begin() + 2);
  }
  std::copy(block + layout.occupancy(), block + layout.size(), node.begin() + s.head);
  return node;
}

// a ⊕ b for two nodes (Chan, Golub & LeVeque 1979): masses, sums and counts
// add; second moments about each part's own mean combine as M_a + M_b +
// (w_a w_b / w)(μ_a − μ_b)(μ_a − μ_b)ᵀ; about given centres they add.
std::vector<double> merge_nodes(const std::vector<double>& a, const std::vector<double>& b, const Moments& s, bool centred) {
  std::vector<double> out(a.size());
  for (Eigen::Index i = 0; i < s.second(); ++i) out[std::size_t(i)] = a[std::size_t(i)] + b[std::size_t(i)];
  tbb::parallel_for(Eigen::Index(0), s.k, [&](Eigen::Index k) {
    const double wa = a[std::size_t(s.mass() + k)], wb = b[std::size_t(s.mass() + k)];
    const double* ma = a.data() + s.second() + k * s.m;
    const double* mb = b.data() + s.second() + k * s.m;
    double* mo = out.data() + s.second() + k * s.m;
    for (Eigen::Index i = 0; i < s.m; ++i) mo[i] = ma[i] + mb[i];
    if (centred || !(wa > 0.0) || !(wb > 0.0)) return;
    const Eigen::Map<const Eigen::VectorXd> sa(a.data() + s.sums() + k * s.d, s.d), sb(b.data() + s.sums() + k * s.d, s.d);
    const Eigen::VectorXd delta = sa / wa - sb / wb;
    const double weight = wa * wb / (wa + wb);
    if (s.full) {
      Eigen::Index at = 0;
      for (Eigen::Index col = 0; col < s.d; ++col)
        for (Eigen::Index row = col; row < s.d; ++row) mo[at++] += weight * delta(row) * delta(col);
    } else {
      for (Eigen::Index i = 0; i < s.d; ++i) mo[i] += weight * delta(i) * delta(i);
    }
  });
  return out;
}

// The statistics of the M-step from the root of the tree.
ComponentStatistics finish_node(const std::vector<double>& node, const Moments& s) {
  ComponentStatistics stats;
  stats.occupancy = Eigen::Map<const Eigen::VectorXd>(node.data() + s.occupancy(), s.k);
  stats.means.resize(s.d, s.k);
  if (s.full) stats.covariances.assign(std::size_t(s.k), Eigen::MatrixXd());
  else stats.variances.resize(s.d, s.k);
  for (Eigen::Index k = 0; k < s.k; ++k) {
    stats.kept_pairs += Eigen::Index(node[std::size_t(s.kept() + k)]);
    const double mass = node[std::size_t(s.mass() + k)];
    const double* m = node.data() + s.second() + k * s.m;
    if (!(mass > 0.0)) {
      stats.means.col(k).setZero();
      if (s.full) stats.covariances[std::size_t(k)] = Eigen::MatrixXd::Zero(s.d, s.d);
      else stats.variances.col(k).setZero();
      continue;
    }
    stats.means.col(k) = Eigen::Map<const Eigen::VectorXd>(node.data() + s.sums() + k * s.d, s.d) / mass;
    if (s.full) {
      Eigen::MatrixXd u(s.d, s.d);
      Eigen::Index at = 0;
      for (Eigen::Index col = 0; col < s.d; ++col)
        for (Eigen::Index row = col; row < s.d; ++row) u(row, col) = u(col, row) = m[at++];
      stats.covariances[std::size_t(k)] = u / mass;
    } else {
      stats.variances.col(k) = Eigen::Map<const Eigen::VectorXd>(m, s.d) / mass;
    }
  }
  return stats;
}

// The fixed reduction tree over blocks [0, B): node [l, r) is the merge of
// [l, mid) and [mid, r), mid = ⌊(l + r)/2⌋, whichever rank computes it. A
// node inside one rank's blocks is computed there without communication;
// any other node by the rank of its first block, which receives its right
// half from the rank of block mid: one message per node whose halves lie on
// two ranks, at most P − 1 of them, at most ⌈log₂ P⌉ on any path.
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

// Node [l, r) from this process's block statistics (every block in it is local).
using Leaf = std::function<std::vector<double>(Eigen::Index)>;

std::vector<double> local_node(Eigen::Index l, Eigen::Index r, const Leaf& leaf, const Moments& s, bool centred) {
  if (r - l == 1) return leaf(l);
  const Eigen::Index mid = (l + r) / 2;
  std::vector<double> left, right;
  tbb::parallel_invoke([&] { left = local_node(l, mid, leaf, s, centred); }, [&] { right = local_node(mid, r, leaf, s, centred); });
  return merge_nodes(left, right, s, centred);
}

// Node [l, r) on the rank that computes it (empty elsewhere). Every rank walks
// the tree in the same post-order, so each send meets its receive and no
// rank waits on one that is waiting on it.
std::vector<double> reduce_node(Eigen::Index l, Eigen::Index r, const ReductionTree& tree, BlockExchange* exchange,
                                const Leaf& leaf, const Moments& s, bool centred, double& bytes) {
  const int me = exchange ? exchange->rank() : 0;
  if (!exchange || tree.local(l, r)) return tree.rank_of(l) == me ? local_node(l, r, leaf, s, centred) : std::vector<double>{};
  const Eigen::Index mid = (l + r) / 2;
  std::vector<double> left = reduce_node(l, mid, tree, exchange, leaf, s, centred, bytes);
  std::vector<double> right = reduce_node(mid, r, tree, exchange, leaf, s, centred, bytes);
  const int at = tree.rank_of(l), from = tree.rank_of(mid);
  if (from != at) {
    if (me == from) exchange->send(at, right);
    if (me == at) {
      right.resize(std::size_t(s.size()));
      exchange->receive(from, right);
    }
    if (me == from || me == at) bytes += double(s.size()) * sizeof(double);
  }
  return me == at ? merge_nodes(left, right, s, centred) : std::vector<double>{};
}

// Offsets of every block's slice in the concatenation of all blocks.
std::vector<std::size_t> block_offsets(const std::vector<BlockLayout>& layouts) {
  std::vector<std::size_t> offsets(layouts.size() + 1, 0);
  for (std::size_t b = 0; b < layouts.size(); ++b) offsets[b + 1] = offsets[b] + std::size_t(layouts[b].size());
  return offsets;
}

// Cholesky factors of every covariance (repairing singular ones), in
// parallel over components; events are reported in component order.
std::vector<Eigen::MatrixXd> factor_all(GmmHmm& model, std::vector<std::string>& events) {
  const int k_count = model.components();
  std::vector<Eigen::MatrixXd> lower;
  if (model.covariance != CovarianceType::full) {
    for (int k = 0; k < k_count; ++k) {
      const int repaired = kernels::repair_variances(model.variances.col(k));
      if (repaired > 0) events.push_back(fmt::format("component {}: {} variance(s) raised to the minimum", k, repaired));
    }
    return lower;
  }
  lower.resize(std::size_t(k_count));
  std::vector<double> jitter(std::size_t(k_count), 0.0);
  tbb::parallel_for(0, k_count, [&](int k) {
    kernels::CovarianceFactor f = kernels::factor_covariance(model.covariances[std::size_t(k)]);
    jitter[std::size_t(k)] = f.jitter;
    lower[std::size_t(k)] = std::move(f.lower);
  });
  for (int k = 0; k < k_count; ++k)
    if (jitter[std::size_t(k)] > 0.0)
      events.push_back(fmt::format("component {}: covariance was singular; added {:.3g} to its diagonal", k, jitter[std::size_t(k)]));
  return lower;
}

// The M-step (Rabiner 1989 eqs. 40a–c, 52–54), in place.
void maximize(GmmHmm& model, const ComponentStatistics& stats, const Eigen::MatrixXd& transitions,
              const Eigen::VectorXd& initial, const Eigen::VectorXd& variance, const TrainingOptions& options,
              std::vector<std::string>& events) {
  const int n = model.states;
  const int m = model.mixtures;
  const bool full = model.covariance == CovarianceType::full;
  if (options.update_initial) model.log_initial = (initial / initial.sum()).array().log();
  if (options.update_transitions) {
    for (int i = 0; i < n; ++i) {
      const double out = transitions.row(i).sum();
      if (out > 0.0)
        model.log_transition.row(i) = (transitions.row(i) / out).array().log();
      else
        events.push_back(fmt::format("state {}: no expected transitions out; kept its transition row", i));
    }
  }
  int floored = 0;
  for (int j = 0; j < n; ++j) {
    const double state_occupancy = stats.occupancy.segment(j * m, m).sum();
    if (state_occupancy < options.min_occupancy) {
      events.push_back(fmt::format("state {}: occupancy {:.3g}; kept its parameters", j, state_occupancy));
      continue;
    }
    if (options.update_weights)
      for (int c = 0; c < m; ++c) model.log_weights(j, c) = std::log(stats.occupancy(j * m + c) / state_occupancy);
    for (int c = 0; c < m; ++c) {
      const int k = j * m + c;
      if (stats.occupancy(k) < options.min_occupancy) continue;  // re-seeded below
      if (options.update_means) model.means.col(k) = stats.means.col(k);
      if (!options.update_covariances) continue;
      if (full) {
        model.covariances[std::size_t(k)] = stats.covariances[std::size_t(k)];
        floored += kernels::regularize_covariance(model.covariances[std::size_t(k)], variance, options.regularization, stats.occupancy(k));
      } else {
        model.variances.col(k) = stats.variances.col(k);
        floored += kernels::regularize_variances(model.variances.col(k), variance, options.regularization);
      }
    }
    // Re-seed empty components by splitting the heaviest one of the state.
    for (int c = 0; c < m; ++c) {
      const int k = j * m + c;
      if (stats.occupancy(k) >= options.min_occupancy) continue;
      Eigen::Index heaviest = 0;
      stats.occupancy.segment(j * m, m).maxCoeff(&heaviest);
      const int h = j * m + int(heaviest);
      const Eigen::VectorXd spread = model.covariance_of(h).diagonal().cwiseSqrt();
      model.means.col(k) = model.means.col(h) + 0.2 * spread;
      model.means.col(h) -= 0.2 * spread;
      if (full) model.covariances[std::size_t(k)] = model.covariances[std::size_t(h)];
      else model.variances.col(k) = model.variances.col(h);
      const double half = model.log_weights(j, int(heaviest)) - std::log(2.0);
      model.log_weights(j, int(heaviest)) = half;
      model.log_weights(j, c) = half;
      const double norm = std::log(exp_exact(model.log_weights.row(j)).sum());
      model.log_weights.row(j).array() -= norm;
      events.push_back(fmt::format("state {}, mixture {}: occupancy {:.3g}; re-seeded by splitting mixture {}", j, c,
                                   stats.occupancy(k), heaviest));
    }
  }
  if (floored > 0) events.push_back(fmt::format("variance floor raised {} diagonal entries", floored));
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

struct BaumWelch::State {
  GmmHmm& model;
  const SequenceSet& data;
  TrainingOptions options;
  Eigen::VectorXd variance;
  tbb::task_arena arena;
  Workspaces workspaces;
  RowMatrix log_joint;  // the frames of one wave of statistics blocks (SPEC §5: O(wave × K), not O(T × K))
  Eigen::Index wave_blocks = 1;  // statistics blocks per wave: enough frames for every thread
  std::vector<Eigen::MatrixXd> transitions;
  std::vector<Eigen::VectorXd> initial;
  std::vector<std::string> events;
  std::vector<Eigen::MatrixXd> lower;
  int iteration = 0;
  double previous = 0.0;
  // Statistics blocks, their layouts and offsets, and this process's share.
  std::vector<Eigen::Index> bounds;
  std::vector<BlockLayout> layouts;
  std::vector<std::size_t> offsets;
  std::vector<Eigen::Index> first_block_of;  // per rank
  Moments moments;
  ReductionTree tree;
  Eigen::Index first_block = 0, last_block = 0;
  SequenceRange range;
  std::vector<Eigen::Index> block_starts;  // first frames of this process's blocks
  ExpectedStatistics* expectation = nullptr;  // set by expectation(): iterate() stops before the M-step
  std::vector<double> mine;  // this process's block statistics (kept: it is large, e.g. 4.6 MB a block for d = 154, K = 48)

  State(GmmHmm& m, const SequenceSet& d, const TrainingOptions& o)
      : model(m),
        data(d),
        options(o),
        variance(global_variance(d)),
        arena(worker_threads(o.threads, "train")),
        transitions(std::size_t(d.size())),
        initial(std::size_t(d.size())),
        bounds(statistics_blocks(d)) {
    for (std::size_t b = 0; b + 1 < bounds.size(); ++b) layouts.emplace_back(m, bounds[b + 1] - bounds[b]);
    offsets = block_offsets(layouts);
    const int ranks = o.exchange ? o.exchange->ranks() : 1, rank = o.exchange ? o.exchange->rank() : 0;
    first_block_of = assign_blocks(d, bounds, ranks);
    if (ranks > 1) {
      int idle = 0;
      for (int r = 0; r < ranks; ++r) idle += first_block_of[std::size_t(r)] == first_block_of[std::size_t(r + 1)];
      if (idle > 0)
        events.push_back(fmt::format("{} of the {} ranks {} no statistics block and {}: the {} frames make {} block{} of at least {} "
                                     "frames, one rank's work at least",
                                     idle, ranks, idle == 1 ? "holds" : "hold", idle == 1 ? "waits" : "wait", d.total_frames(), layouts.size(),
                                     layouts.size() == 1 ? "" : "s", kStatisticsBlockFrames));
    }
    moments = {2 + m.states * m.states + m.states, m.components(), m.dim,
               m.covariance == CovarianceType::full ? m.dim * (m.dim + 1) / 2 : m.dim, m.covariance == CovarianceType::full};
    tree = {Eigen::Index(layouts.size()), first_block_of};
    first_block = first_block_of[std::size_t(rank)];
    last_block = first_block_of[std::size_t(rank + 1)];
    range = sequences_of_blocks(d, bounds, first_block, last_block);
    for (Eigen::Index b = first_block; b < last_block; ++b) block_starts.push_back(sequences_of_blocks(d, bounds, b, b + 1).frame_begin);
    // Waves: as many blocks as TrainingOptions::e_step_bytes holds, at least two per thread, of equal size.
    const Eigen::Index blocks = last_block - first_block;
    const double block_bytes = double(kStatisticsBlockFrames) * double(m.components()) * sizeof(double);
    const Eigen::Index fit = Eigen::Index(std::min(double(std::max<Eigen::Index>(blocks, 1)), double(o.e_step_bytes) / block_bytes));
    const Eigen::Index widest = std::max<Eigen::Index>({fit, 2 * Eigen::Index(arena.max_concurrency()), 1});
    const Eigen::Index waves = std::max<Eigen::Index>((blocks + widest - 1) / widest, 1);
    wave_blocks = std::max<Eigen::Index>((blocks + waves - 1) / waves, 1);
    mine.resize(offsets[std::size_t(last_block)] - offsets[std::size_t(first_block)]);
  }
};

std::vector<Eigen::Index> statistics_blocks(const SequenceSet& data) {
  std::vector<Eigen::Index> bounds = {0};
  Eigen::Index frames = 0;
  for (Eigen::Index s = 0; s < data.size(); ++s) {
    frames += data.length(s);
    if (frames >= kStatisticsBlockFrames) {
      bounds.push_back(s + 1);
      frames = 0;
    }
  }
  if (bounds.back() != data.size()) bounds.push_back(data.size());
  return bounds;
}

std::vector<Eigen::Index> assign_blocks(const SequenceSet& data, const std::vector<Eigen::Index>& bounds, int ranks) {
  if (ranks < 1) fail("assign_blocks: {} ranks", ranks);
  const Eigen::Index blocks = Eigen::Index(bounds.size()) - 1;
  // before[b]: frames in blocks [0, b).
  std::vector<double> before(bounds.size(), 0.0);
  for (Eigen::Index b = 0; b < blocks; ++b)
    before[std::size_t(b + 1)] = double(sequences_of_blocks(data, bounds, 0, b + 1).frame_end);
  std::vector<Eigen::Index> first = {0};
  for (int r = 1; r < ranks; ++r) {
    // The block boundary nearest to r/ranks of the frames, never before the previous rank's.
    const double target = before.back() * double(r) / double(ranks);
    Eigen::Index best = first.back();
    for (Eigen::Index b = first.back(); b <= blocks; ++b)
      if (std::abs(before[std::size_t(b)] - target) < std::abs(before[std::size_t(best)] - target)) best = b;
    first.push_back(best);
  }
  first.push_back(blocks);
  return first;
}

void check_trainable(std::int64_t states, std::int64_t mixtures, const SequenceSet& data, std::string_view who) {
  if (states < 1) fail("{}: the number of states must be at least 1, got {}", who, states);
  if (mixtures < 1) fail("{}: the number of mixtures must be at least 1, got {}", who, mixtures);
  const std::int64_t frames = data.total_frames();
  if (states > frames || mixtures > frames || states * mixtures > frames)
    fail("{}: N = {} states × M = {} mixtures is more components than the {} training frames (at most one component per frame: "
         "N·M ≤ {})",
         who, states, mixtures, frames, frames);
  const double k = double(states * mixtures), d = double(data.dim()), n = double(states);
  const double bytes = 8.0 * (double(data.size() + 2) * n * n + double(frames) * k + 3.0 * k * d * d + k * d);
  const double memory = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
  if (memory > 0 && bytes > memory)
    fail("{}: training N = {}, M = {} on {} frames in {} sequences of {} dimensions needs about {:.1f} GB, more than this machine's {:.1f} GB",
         who, states, mixtures, frames, data.size(), data.dim(), bytes / 1e9, memory / 1e9);
}

void validate(const kernels::CovarianceRegularization& r, std::string_view who) {
  if (!(std::isfinite(r.relative_floor) && r.relative_floor >= 0.0))
    fail("{}: the variance floor must be finite and ≥ 0 (a fraction of the global variance), got {}", who, r.relative_floor);
  if (!(std::isfinite(r.diagonal_prior) && r.diagonal_prior >= 0.0))
    fail("{}: the diagonal prior must be finite and ≥ 0, got {}", who, r.diagonal_prior);
  if (!(std::isfinite(r.shrinkage_frames) && r.shrinkage_frames >= 0.0))
    fail("{}: the shrinkage must be finite and ≥ 0 pseudo-frames, got {}", who, r.shrinkage_frames);
}

BaumWelch::BaumWelch(GmmHmm& model, const SequenceSet& data, const TrainingOptions& options) {
  validate(model, "train");
  check_data(model, data, "train");
  check_trainable(model.states, model.mixtures, data, "train");
  validate(options.regularization, "train");
  if (!(options.min_occupancy >= 0.0 && std::isfinite(options.min_occupancy)))
    fail("train: the minimum occupancy must be finite and ≥ 0, got {}", options.min_occupancy);
  if (options.max_iterations < 0) fail("train: max_iterations must be ≥ 0, got {}", options.max_iterations);
  if (!(options.tolerance >= 0.0 && std::isfinite(options.tolerance))) fail("train: tolerance must be finite and ≥ 0, got {}", options.tolerance);
  if (!(options.posterior_threshold >= 0.0 && options.posterior_threshold < 1.0))
    fail("train: posterior threshold must be in [0, 1), got {}", options.posterior_threshold);
  state_ = std::make_unique<State>(model, data, options);
  state_->lower = factor_all(model, state_->events);
}

BaumWelch::~BaumWelch() = default;

ExpectedStatistics BaumWelch::expectation() {
  ExpectedStatistics out;
  state_->expectation = &out;
  try {
    iterate();
  } catch (...) {
    state_->expectation = nullptr;
    throw;
  }
  state_->expectation = nullptr;
  return out;
}

void BaumWelch::model_changed() {
  validate(state_->model, "train");
  check_data(state_->model, state_->data, "train");
  state_->lower = factor_all(state_->model, state_->events);
}

IterationRecord BaumWelch::iterate() {
  State& st = *state_;
  GmmHmm& model = st.model;
  IterationRecord record;
  st.arena.execute([&] {
    auto clock = std::chrono::steady_clock::now();
    const auto iteration_start = clock;
    const auto lap = [&clock] {
      const auto now = std::chrono::steady_clock::now();
      const double seconds = std::chrono::duration<double>(now - clock).count();
      clock = now;
      return seconds;
    };
    record.iteration = ++st.iteration;
    record.events = std::move(st.events);
    st.events.clear();
    // E-step, wave by wave of statistics blocks (so that the log-joints and posteriors held are those of one
    // wave): phase 1, the log-joints of its frames; phase 2, forward-backward per sequence and per block the
    // sums in sequence order; phase 3, per-block component statistics. Each block's result is the same
    // whatever the waves: tasks are counted from block starts, sequences and blocks are independent.
    const Emissions emissions(model, st.lower, st.options.density, st.options.precision);
    const Chain chain = make_chain(model);
    record.density = emissions.form();
    std::vector<double>& mine = st.mine;
    const int n = model.states;
    for (Eigen::Index w0 = st.first_block; w0 < st.last_block; w0 += st.wave_blocks) {
      const Eigen::Index w1 = std::min(st.last_block, w0 + st.wave_blocks);
      const SequenceRange wave = sequences_of_blocks(st.data, st.bounds, w0, w1);
      const std::vector<Eigen::Index> starts(st.block_starts.begin() + (w0 - st.first_block), st.block_starts.begin() + (w1 - st.first_block));
      compute_log_joint(emissions, st.data, wave, starts, st.log_joint, st.workspaces, true);
      record.phase_seconds.densities += lap();
      const std::vector<SequenceOutcome> outcomes = run_forward_backward(
          chain, model.mixtures, emissions, st.data, wave, st.log_joint, &st.transitions, &st.initial, st.workspaces);
      for (Eigen::Index b = w0; b < w1; ++b) {
        const BlockLayout& layout = st.layouts[std::size_t(b)];
        double* block = mine.data() + (st.offsets[std::size_t(b)] - st.offsets[std::size_t(st.first_block)]);
        std::fill(block, block + layout.occupancy(), 0.0);  // the sums below; phase 3 writes all the rest
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> transitions(block + layout.transitions(), n, n);
        Eigen::Map<Eigen::VectorXd> initial(block + layout.initial(), n);
        for (Eigen::Index s = st.bounds[std::size_t(b)]; s < st.bounds[std::size_t(b + 1)]; ++s) {
          const SequenceOutcome& o = outcomes[std::size_t(s - wave.first)];
          if (!std::isfinite(o.log_likelihood)) fail("train: sequence {} has zero likelihood under the model", s);
          block[0] += o.log_likelihood;
          block[layout.fell_back() + (s - st.bounds[std::size_t(b)])] = o.fell_back ? 1.0 : 0.0;
          transitions += st.transitions[std::size_t(s)];
          initial += st.initial[std::size_t(s)];
        }
      }
      record.phase_seconds.forward_backward += lap();
      accumulate_blocks(st.data, wave, st.log_joint, model.covariance, st.options.posterior_threshold,
                        st.options.update_means ? nullptr : &model.means, st.bounds, w0, w1, st.layouts, st.offsets,
                        mine.data() + (st.offsets[std::size_t(w0)] - st.offsets[std::size_t(st.first_block)]), st.workspaces);
      record.phase_seconds.statistics += lap();
    }
    // Every block's statistics merged up the fixed tree (across processes: the root broadcast).
    BlockExchange* exchange = st.options.exchange;
    const Leaf leaf = [&](Eigen::Index b) {
      const double* block = mine.data() + (st.offsets[std::size_t(b)] - st.offsets[std::size_t(st.first_block)]);
      return block_node(block, st.layouts[std::size_t(b)], st.moments);
    };
    const bool centred = !st.options.update_means;
    // The sequences whose scaled recursion underflowed (rare: gathered only when the root counts some).
    std::vector<double> fell_back;
    for (Eigen::Index b = st.first_block; b < st.last_block; ++b) {
      const double* block = mine.data() + (st.offsets[std::size_t(b)] - st.offsets[std::size_t(st.first_block)]);
      for (Eigen::Index i = 0; i < st.layouts[std::size_t(b)].sequences; ++i)
        if (block[st.layouts[std::size_t(b)].fell_back() + i] != 0.0) fell_back.push_back(double(st.bounds[std::size_t(b)] + i));
    }
    std::vector<double> root;
    if (exchange) {
      const std::size_t ranks = std::size_t(exchange->ranks());
      exchange->allgather({}, std::vector<std::size_t>(ranks, 0));  // a barrier: the wait for the slowest process
      record.phase_seconds.waiting = lap();
      double bytes = 0.0;
      root = reduce_node(0, st.tree.blocks, st.tree, exchange, leaf, st.moments, centred, bytes);
      root.resize(std::size_t(st.moments.size()));
      exchange->broadcast(root, st.tree.rank_of(0));
      bytes += double(root.size()) * sizeof(double);
      if (root[1] > 0.0) {
        const std::vector<double> counts = exchange->allgather(std::vector<double>{double(fell_back.size())}, std::vector<std::size_t>(ranks, 1));
        std::vector<std::size_t> owned(ranks);
        for (std::size_t r = 0; r < ranks; ++r) owned[r] = std::size_t(counts[r]);
        fell_back = exchange->allgather(fell_back, owned);
      }
      record.exchanged_bytes = bytes;
      record.reduced_bytes = double(root.size()) * sizeof(double);
      record.phase_seconds.exchange = lap();
    } else {
      root = local_node(0, st.tree.blocks, leaf, st.moments, centred);
      record.phase_seconds.statistics += lap();
    }
    for (double sequence : fell_back)
      record.events.push_back(fmt::format("sequence {}: scaled recursion underflowed; used the log-domain one", std::int64_t(sequence)));
    const double log_likelihood = root[0];
    const Eigen::MatrixXd transition_total =
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(root.data() + 2, n, n);
    const Eigen::VectorXd initial_total = Eigen::Map<const Eigen::VectorXd>(root.data() + 2 + n * n, n);
    const ComponentStatistics stats = finish_node(root, st.moments);
    record.log_likelihood = log_likelihood;
    record.relative_change = record.iteration == 1 ? 0.0 : (log_likelihood - st.previous) / std::abs(st.previous);
    if (record.relative_change < -kLikelihoodSlack) {
      record.decreased = true;
      record.events.push_back(fmt::format("log-likelihood decreased by {:.6g} (relative {:.3g}) from the previous iteration",
                                          st.previous - log_likelihood, -record.relative_change));
    }
    record.statistics_fraction = double(stats.kept_pairs) / (double(st.data.total_frames()) * double(model.components()));
    st.previous = log_likelihood;
    if (st.expectation) {  // expectation(): the caller does the M-step
      *st.expectation = {log_likelihood, initial_total, transition_total, stats};
      record.seconds = seconds_since(iteration_start);
      return;
    }
    // M-step, and the factors the next E-step needs.
    maximize(model, stats, transition_total, initial_total, st.variance, st.options, st.events);
    st.lower = factor_all(model, st.events);
    record.phase_seconds.maximization = lap();
    record.seconds = seconds_since(iteration_start);
  });
  return record;
}

TrainingReport train(GmmHmm& model, const SequenceSet& data, const TrainingOptions& options,
                     const IterationCallback& on_iteration) {
  const auto start = std::chrono::steady_clock::now();
  BaumWelch trainer(model, data, options);
  TrainingReport report;
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    report.iterations.push_back(trainer.iterate());
    const IterationRecord& record = report.iterations.back();
    if (on_iteration) on_iteration(record);
    report.decreases += record.decreased;
    if (iteration > 1 && !record.decreased && record.relative_change < options.tolerance) {
      report.converged = true;
      break;
    }
  }
  report.seconds = seconds_since(start);
  return report;
}

std::vector<double> score(const GmmHmm& model, const SequenceSet& data, int threads, DensityForm density) {
  validate(model, "score");
  check_data(model, data, "score");
  const Emissions emissions(model, density, "score");
  const Chain chain = make_chain(model);
  std::vector<double> result(std::size_t(data.size()));
  in_arena(threads, [&] {
    Workspaces workspaces;
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, data.size(), 1), [&](const tbb::blocked_range<Eigen::Index>& range) {
      Workspace& w = workspaces.local();
      RowMatrix log_joint;
      for (Eigen::Index s = range.begin(); s < range.end(); ++s) {
        log_joint.resize(data.length(s), model.components());
        emissions.log_joint(data.sequence(s), log_joint, w);
        ForwardBackwardResult r = forward_log_likelihood(chain, model.mixtures, log_joint, w);
        if (r.underflow) {
          emissions.log_joint(data.sequence(s), log_joint, w);
          RowMatrix state_posteriors(log_joint.rows(), model.states);
          Eigen::MatrixXd counts = Eigen::MatrixXd::Zero(model.states, model.states);
          r = reference::forward_backward(chain, model.mixtures, log_joint, state_posteriors, counts);
        }
        result[std::size_t(s)] = r.log_likelihood;
      }
    });
  });
  return result;
}

std::vector<ViterbiPath> decode(const GmmHmm& model, const SequenceSet& data, int threads, DensityForm density) {
  validate(model, "decode");
  check_data(model, data, "decode");
  const Emissions emissions(model, density, "decode");
  const Chain chain = make_chain(model);
  std::vector<ViterbiPath> result(std::size_t(data.size()));
  in_arena(threads, [&] {
    Workspaces workspaces;
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, data.size(), 1), [&](const tbb::blocked_range<Eigen::Index>& range) {
      Workspace& w = workspaces.local();
      RowMatrix log_joint;
      for (Eigen::Index s = range.begin(); s < range.end(); ++s) {
        log_joint.resize(data.length(s), model.components());
        emissions.log_joint(data.sequence(s), log_joint, w);
        result[std::size_t(s)] = viterbi(chain, model.mixtures, log_joint, w);
      }
    });
  });
  return result;
}

ComponentStatistics component_statistics(const SequenceSet& data, const RowMatrix& posteriors, CovarianceType type,
                                         double posterior_threshold, int threads) {
  if (posteriors.rows() != data.total_frames())
    fail("component_statistics: {} posterior rows for {} frames", posteriors.rows(), data.total_frames());
  ComponentStatistics stats;
  in_arena(threads, [&] {
    Workspaces workspaces;
    const std::vector<Eigen::Index> bounds = statistics_blocks(data);
    std::vector<BlockLayout> layouts;
    for (std::size_t b = 0; b + 1 < bounds.size(); ++b) layouts.emplace_back(posteriors.cols(), data.dim(), type, bounds[b + 1] - bounds[b]);
    const std::vector<std::size_t> offsets = block_offsets(layouts);
    std::vector<double> all(offsets.back(), 0.0);
    const Eigen::Index blocks = Eigen::Index(layouts.size());
    accumulate_blocks(data, whole(data), posteriors, type, posterior_threshold, nullptr, bounds, 0, blocks, layouts, offsets, all.data(),
                      workspaces);
    const Moments m{0, posteriors.cols(), data.dim(), type == CovarianceType::full ? data.dim() * (data.dim() + 1) / 2 : data.dim(),
                    type == CovarianceType::full};
    const Leaf leaf = [&](Eigen::Index b) { return block_node(all.data() + offsets[std::size_t(b)], layouts[std::size_t(b)], m); };
    stats = finish_node(local_node(0, blocks, leaf, m, false), m);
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
    Workspaces workspaces;
    compute_log_joint(emissions, data, whole(data), {0}, result.components, workspaces);
    const auto outcomes =
        run_forward_backward(chain, model.mixtures, emissions, data, whole(data), result.components, nullptr, nullptr, workspaces);
    for (const auto& o : outcomes) result.log_likelihoods.push_back(o.log_likelihood);
  });
  return result;
}

}  // namespace avmap::hmm
