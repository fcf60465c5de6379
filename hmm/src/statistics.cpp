// The E-step's third phase: component statistics per block (statistics.hpp).
#include "statistics.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/simd.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstring>

namespace avmap::hmm::detail {
namespace {

// Phase 3, the exact form, for components [k0, k0 + ks) (ks ≤ kMaxSparseChunk)
// of one block: each component's kept frames gathered in frame order, Σγx,
// then ZᵀZ of the rows √γ_t (x_t − c) about the centre c (the kept frames'
// own mean unless `centers`): two passes within the block.
constexpr Eigen::Index kMaxSparseChunk = 8;

// One statistics task: a block's frames, its posteriors and where its statistics go.
struct BlockTask {
  const SequenceSet& data;
  const RowMatrix& posteriors;  // the frames of `range`, frame-major
  const SequenceRange& range;
  const SequenceRange block;
  const Accumulator& stats;     // the block's
  double threshold;
  const Eigen::MatrixXd* centers;
  bool full;
};

void sparse_statistics(const BlockTask& task, Eigen::Index k0, Eigen::Index ks, StatisticsScratch& w) {
  const Eigen::Index d = task.data.dim();
  const Eigen::Index t0 = task.block.frame_begin - task.range.frame_begin, total = task.block.frames();
  const Accumulator& stats = task.stats;
  const double* frames = task.data.frames().data();
  // Kept frames and weights of component k0 + j at [j·T, j·T + count_j).
  Eigen::Index* index = w.indices.reserve(std::size_t(ks * total));
  double* weight = w.gathered_weights.reserve(std::size_t(ks * total));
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
    stats.occupancy(k) = occupancy[j];
    stats.kept(k) = double(n);
    const Eigen::Map<const Eigen::VectorXd> weights(weight + j * total, n);
    const double mass = weights.sum();
    stats.mass(k) = mass;
    if (!(mass > 0.0)) {
      stats.sum(k).setZero();
      stats.second(k).setZero();
      continue;
    }
    // Gather the kept frames; Σγx in frame order.
    RowMap x(w.gathered.reserve(std::size_t(std::max<Eigen::Index>(n, 1) * d)), n, d);
    const Eigen::Index* rows = index + j * total;
    for (Eigen::Index r = 0; r < n; ++r)
      std::memcpy(x.row(r).data(), frames + rows[r] * d, sizeof(double) * std::size_t(d));
    const Eigen::VectorXd sum = x.transpose() * weights;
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
      for (Eigen::Index col = 0; col < d; ++col, at += d - col + 1) stats.second(k).segment(at, d - col) = u.col(col).tail(d - col);
    } else {
      // Into an aligned vector first: Eigen peels a vectorised reduction to the destination's alignment, and
      // its scalar and packet paths round differently, so writing into the accumulator (whose alignment
      // follows the layout) would make the last bits depend on where the component sits.
      const Eigen::VectorXd second = x.colwise().squaredNorm().transpose();
      stats.second(k) = second;
    }
    stats.sum(k) = sum;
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

void feature_statistics(const BlockTask& task, const Eigen::VectorXd& shift, Eigen::Index k0, Eigen::Index ks, StatisticsScratch& w) {
  const Eigen::Index d = task.data.dim();
  const Eigen::Index m = task.stats.shape().moments();
  const Eigen::Index features = 1 + d + m;
  const Eigen::Index t0 = task.block.frame_begin - task.range.frame_begin, total = task.block.frames();
  const Accumulator& stats = task.stats;
  const Eigen::Index panel = std::clamp<Eigen::Index>(kFeaturePanelBytes / (8 * features), 8, 256);
  RowMap moments(w.feature_moments.reserve(std::size_t(ks * features)), ks, features);
  double* phi_memory = w.features.reserve(std::size_t(panel * features));
  double* packed = w.packed_features.reserve(kernels::packed_size(std::size_t(panel), std::size_t(features)));
  const Eigen::Index runs = (ks + kFeatureTile - 1) / kFeatureTile;
  // G, a run of kFeatureTile columns at a time (the last run's rows as wide as the others).
  double* kept_posteriors = w.kept_posteriors.reserve(std::size_t(panel * runs * kFeatureTile));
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
    stats.occupancy(k) = occupancy(j);
    stats.kept(k) = double(kept[std::size_t(j)]);
    stats.mass(k) = mass;
    Eigen::Map<Eigen::VectorXd> second = stats.second(k);
    if (!(mass > 0.0)) {
      stats.sum(k).setZero();
      second.setZero();
      continue;
    }
    const Eigen::VectorXd shifted = moments.row(j).segment(1, d).transpose();  // Σγ(x − s)
    const Eigen::VectorXd sum = shifted + mass * shift;  // aligned, as in the exact form
    stats.sum(k) = sum;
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
// its accumulator in `out` (block b at (b − first_block) · shape.size()).
// posteriors holds the frames of `range` (frame-major). Full covariances of
// d ≤ kFeatureMaxDim take the feature form, the others the exact form. Tasks
// are (block, group of components): groups of up to 8 (one cache line of a
// posterior row) in the exact form, kFeatureGroup in the feature form; each
// lists its frames in frame order, so that the result does not depend on how
// tasks are spread over threads.
constexpr Eigen::Index kFeatureMaxDim = 24;  // at d = 40 the exact form is faster (bench_hmm N = 48, M = 8: 85 against 105–135 ms)

}  // namespace

void accumulate_blocks(const SequenceSet& data, const SequenceRange& range, const RowMatrix& posteriors, const AccumulatorShape& shape,
                       double threshold, const Eigen::MatrixXd* centers, const std::vector<Eigen::Index>& bounds,
                       Eigen::Index first_block, Eigen::Index last_block, double* out,
                       const std::function<StatisticsScratch&()>& scratch) {
  const Eigen::Index k_count = posteriors.cols();
  const Eigen::Index d = data.dim();
  const bool full = shape.full;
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
    StatisticsScratch& w = scratch();
    for (std::size_t i = range_of_tasks.begin(); i < range_of_tasks.end(); ++i) {
      const auto [b, k0, ks] = tasks[i];
      const Accumulator block_stats(shape, out + (b - first_block) * shape.size());
      const BlockTask task{data, posteriors, range, sequences_of_blocks(data, bounds, b, b + 1), block_stats, threshold, centers, full};
      if (features) feature_statistics(task, shifts[std::size_t(b - first_block)], k0, ks, w);
      else sparse_statistics(task, k0, ks, w);
    }
  });
}

}  // namespace avmap::hmm::detail
