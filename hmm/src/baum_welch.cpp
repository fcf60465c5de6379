// Baum-Welch training (baum_welch.hpp): the statistics blocks and their owners, and the trainer, one
// iteration as a sequence of named steps over the E-step's phases (e_step.hpp, statistics.hpp), the
// reduction tree (reduction.hpp) and the M-step (maximization.hpp).
#include "avmap/hmm/baum_welch.hpp"

#include "avmap/hmm/accumulator.hpp"
#include "avmap/hmm/initialize.hpp"
#include "avmap/kernels/error.hpp"
#include "e_step.hpp"
#include "maximization.hpp"
#include "reduction.hpp"
#include "statistics.hpp"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include <unistd.h>

namespace avmap::hmm {
namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Seconds since the last lap, for the phases of an iteration.
struct Stopwatch {
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now(), last = start;
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double seconds = std::chrono::duration<double>(now - last).count();
    last = now;
    return seconds;
  }
};

}  // namespace

std::vector<Eigen::Index> statistics_blocks(const std::vector<Eigen::Index>& lengths, Eigen::Index block_frames) {
  if (block_frames < 1 || block_frames > kMaxBlockFrames) fail("statistics blocks: {} frames a block, not 1 to 2^40", block_frames);
  const Eigen::Index sequences = Eigen::Index(lengths.size());
  std::vector<Eigen::Index> bounds = {0};
  Eigen::Index frames = 0;
  for (Eigen::Index s = 0; s < sequences; ++s) {
    frames += lengths[std::size_t(s)];
    if (frames >= block_frames) {
      bounds.push_back(s + 1);
      frames = 0;
    }
  }
  if (bounds.back() != sequences) bounds.push_back(sequences);
  return bounds;
}

std::vector<Eigen::Index> statistics_blocks(const SequenceSet& data, Eigen::Index block_frames) {
  return statistics_blocks(data.lengths(), block_frames);
}

std::vector<Eigen::Index> assign_blocks(const std::vector<Eigen::Index>& lengths, const std::vector<Eigen::Index>& bounds, int ranks) {
  if (ranks < 1) fail("assign_blocks: {} ranks", ranks);
  const Eigen::Index blocks = Eigen::Index(bounds.size()) - 1;
  // before[b]: frames in blocks [0, b).
  std::vector<double> before(bounds.size(), 0.0);
  for (Eigen::Index b = 0; b < blocks; ++b) {
    Eigen::Index frames = 0;
    for (Eigen::Index s = bounds[std::size_t(b)]; s < bounds[std::size_t(b + 1)]; ++s) frames += lengths[std::size_t(s)];
    before[std::size_t(b + 1)] = before[std::size_t(b)] + double(frames);
  }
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

std::vector<Eigen::Index> assign_blocks(const SequenceSet& data, const std::vector<Eigen::Index>& bounds, int ranks) {
  return assign_blocks(data.lengths(), bounds, ranks);
}

std::pair<Eigen::Index, Eigen::Index> shard_sequences(const std::vector<Eigen::Index>& lengths, Eigen::Index block_frames, int rank,
                                                      int ranks) {
  if (rank < 0 || rank >= ranks) fail("shard_sequences: rank {} of {}", rank, ranks);
  const std::vector<Eigen::Index> bounds = statistics_blocks(lengths, block_frames);
  const std::vector<Eigen::Index> first = assign_blocks(lengths, bounds, ranks);
  return {bounds[std::size_t(first[std::size_t(rank)])], bounds[std::size_t(first[std::size_t(rank + 1)])]};
}

namespace {

// check_trainable on counts: every frame for the component count, the frames this process holds for its memory.
void check_trainable(std::int64_t states, std::int64_t mixtures, std::int64_t frames, std::int64_t held_sequences, std::int64_t held_frames,
                     std::int64_t dim, std::string_view who) {
  if (states < 1) fail("{}: the number of states must be at least 1, got {}", who, states);
  if (mixtures < 1) fail("{}: the number of mixtures must be at least 1, got {}", who, mixtures);
  if (states > frames || mixtures > frames || states * mixtures > frames)
    fail("{}: N = {} states × M = {} mixtures is more components than the {} training frames (at most one component per frame: "
         "N·M ≤ {})",
         who, states, mixtures, frames, frames);
  const double k = double(states * mixtures), d = double(dim), n = double(states);
  const double bytes = 8.0 * (double(held_sequences + 2) * n * n + double(held_frames) * k + 3.0 * k * d * d + k * d);
  const double memory = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
  if (memory > 0 && bytes > memory)
    fail("{}: training N = {}, M = {} on {} frames in {} sequences of {} dimensions needs about {:.1f} GB, more than this machine's {:.1f} GB",
         who, states, mixtures, held_frames, held_sequences, dim, bytes / 1e9, memory / 1e9);
}

}  // namespace

void check_trainable(std::int64_t states, std::int64_t mixtures, const SequenceSet& data, std::string_view who) {
  check_trainable(states, mixtures, data.total_frames(), data.size(), data.total_frames(), data.dim(), who);
}

void validate_block_frames(std::int64_t block_frames) {
  if (block_frames < 1 || block_frames > kMaxBlockFrames) fail("train: --block-frames takes 1 to 2^40 frames, got {}", block_frames);
}

void validate(const kernels::CovarianceRegularization& r, std::string_view who) {
  if (!(std::isfinite(r.relative_floor) && r.relative_floor >= 0.0))
    fail("{}: the variance floor must be finite and ≥ 0 (a fraction of the global variance), got {}", who, r.relative_floor);
  if (!(std::isfinite(r.diagonal_prior) && r.diagonal_prior >= 0.0))
    fail("{}: the diagonal prior must be finite and ≥ 0, got {}", who, r.diagonal_prior);
  if (!(std::isfinite(r.shrinkage_frames) && r.shrinkage_frames >= 0.0))
    fail("{}: the shrinkage must be finite and ≥ 0 pseudo-frames, got {}", who, r.shrinkage_frames);
}

// What the trainer keeps between iterations.
struct BaumWelch::State {
  GmmHmm& model;
  SequenceShard shard;
  const SequenceSet& data;  // shard.held: sequence s here is the set's shard.first + s
  TrainingOptions options;
  Eigen::Index total_frames = 0;  // of the whole set
  Eigen::VectorXd variance;  // global, per dimension: the floors' reference (block_variance)
  tbb::task_arena arena;
  detail::ThreadScratch scratch;
  RowMatrix log_joint;  // the frames of one wave of statistics blocks (SPEC §5: O(wave × K), not O(T × K))
  RowMatrix upper_joint;  // bounded densities: the wave's upper log-joints (density_bound.hpp)
  // Bounded densities: every held frame's distance bounds (frames × K floats), valid for the model in
  // previous_means / previous_lower after an E-step, until model_changed().
  DistanceMatrix distances;
  bool distances_valid = false;
  Eigen::MatrixXd previous_means;
  std::vector<Eigen::MatrixXd> previous_lower;
  Eigen::Index wave_blocks = 1;  // statistics blocks per wave: enough frames for every thread
  std::vector<Eigen::MatrixXd> transitions;  // per sequence, phase 2
  std::vector<Eigen::VectorXd> initial;      // per sequence, phase 2
  std::vector<char> fell_back;               // per sequence: the scaled recursion underflowed this iteration
  std::vector<std::string> events;
  std::vector<Eigen::MatrixXd> lower;
  int iteration = 0;
  double previous = 0.0;
  bool precision_changed = false;  // since the last iteration (set_precision): not judged for a decrease
  // Statistics blocks and this process's share: its blocks' accumulators, one after the other.
  std::vector<Eigen::Index> bounds;           // in the set's sequence numbers
  std::vector<Eigen::Index> local_bounds;     // the same in data's (bounds − shard.first; meaningful for this process's blocks)
  std::vector<Eigen::Index> first_block_of;  // per rank
  AccumulatorShape shape;
  detail::ReductionTree tree;
  Eigen::Index first_block = 0, last_block = 0;
  detail::SequenceRange range;
  std::vector<Eigen::Index> block_starts;  // first frames of this process's blocks
  ExpectedStatistics* expectation = nullptr;  // set by expectation(): iterate() stops before the M-step
  std::vector<double> mine;  // this process's block accumulators (kept: it is large, e.g. 4.6 MB a block for d = 154, K = 48)

  State(GmmHmm& m, SequenceShard s, const TrainingOptions& o)
      : model(m),
        shard(std::move(s)),
        data(shard.held),
        options(o),
        total_frames(shard.total_frames()),
        arena(worker_threads(o.threads, "train")),
        transitions(std::size_t(data.size())),
        initial(std::size_t(data.size())),
        fell_back(std::size_t(data.size()), 0),
        bounds(statistics_blocks(shard.lengths, o.block_frames)),
        shape(AccumulatorShape::of(m)) {
    const Eigen::Index blocks = Eigen::Index(bounds.size()) - 1;
    const int ranks = o.exchange ? o.exchange->ranks() : 1, rank = o.exchange ? o.exchange->rank() : 0;
    first_block_of = assign_blocks(shard.lengths, bounds, ranks);
    if (ranks > 1) {
      int idle = 0;
      for (int r = 0; r < ranks; ++r) idle += first_block_of[std::size_t(r)] == first_block_of[std::size_t(r + 1)];
      if (idle > 0)
        events.push_back(fmt::format("{} of the {} ranks {} no statistics block and {}: the {} frames make {} block{} of at least {} "
                                     "frames, one rank's work at least",
                                     idle, ranks, idle == 1 ? "holds" : "hold", idle == 1 ? "waits" : "wait", total_frames, blocks,
                                     blocks == 1 ? "" : "s", o.block_frames));
    }
    tree = {blocks, first_block_of};
    first_block = first_block_of[std::size_t(rank)];
    last_block = first_block_of[std::size_t(rank + 1)];
    const Eigen::Index need_first = bounds[std::size_t(first_block)], need_last = bounds[std::size_t(last_block)];
    if (need_first < need_last && (need_first < shard.first || need_last > shard.first + data.size()))
      fail("train: this process holds sequences [{}, {}) of {}, but its statistics blocks {} to {} are sequences [{}, {})", shard.first,
           shard.first + data.size(), shard.lengths.size(), first_block, last_block - 1, need_first, need_last);
    local_bounds.resize(bounds.size());
    for (std::size_t b = 0; b < bounds.size(); ++b) local_bounds[b] = bounds[b] - shard.first;
    range = first_block < last_block ? detail::sequences_of_blocks(data, local_bounds, first_block, last_block) : detail::SequenceRange{};
    for (Eigen::Index b = first_block; b < last_block; ++b)
      block_starts.push_back(detail::sequences_of_blocks(data, local_bounds, b, b + 1).frame_begin);
    // Waves: as many blocks as TrainingOptions::e_step_bytes holds, at least two per thread, of equal size.
    const Eigen::Index owned = last_block - first_block;
    const double block_bytes = double(std::min<Eigen::Index>(o.block_frames, total_frames)) * double(m.components()) * sizeof(double);
    const Eigen::Index fit = Eigen::Index(std::min(double(std::max<Eigen::Index>(owned, 1)), double(o.e_step_bytes) / block_bytes));
    const Eigen::Index widest = std::max<Eigen::Index>({fit, 2 * Eigen::Index(arena.max_concurrency()), 1});
    const Eigen::Index waves = std::max<Eigen::Index>((owned + widest - 1) / widest, 1);
    wave_blocks = std::max<Eigen::Index>((owned + waves - 1) / waves, 1);
    mine.resize(std::size_t(owned * shape.size()));
    variance = block_variance();
  }

  // The floors' reference: the per-dimension population variance of every frame of the set, two-pass (the
  // mean, then the centred squares), each pass summed per statistics block in frame order and the blocks'
  // sums added in block order on every process, so it is the same bits for any number of processes.
  Eigen::VectorXd block_variance() {
    const Eigen::Index dim = model.dim, owned = last_block - first_block, blocks = Eigen::Index(bounds.size()) - 1;
    auto over_blocks = [&](const auto& add_frame) {
      std::vector<double> mine_sums(std::size_t(owned * dim), 0.0);
      arena.execute([&] {
        tbb::parallel_for(Eigen::Index(0), owned, [&](Eigen::Index i) {
          const detail::SequenceRange r = detail::sequences_of_blocks(data, local_bounds, first_block + i, first_block + i + 1);
          Eigen::Map<Eigen::RowVectorXd> sum(mine_sums.data() + i * dim, dim);
          for (Eigen::Index t = r.frame_begin; t < r.frame_end; ++t) add_frame(sum, data.frames().row(t));
        });
      });
      std::vector<double> all = mine_sums;
      if (options.exchange) {
        std::vector<std::size_t> counts;
        for (std::size_t r = 0; r + 1 < first_block_of.size(); ++r)
          counts.push_back(std::size_t((first_block_of[r + 1] - first_block_of[r]) * dim));
        all = options.exchange->allgather(mine_sums, counts);
      }
      Eigen::RowVectorXd total = Eigen::RowVectorXd::Zero(dim);
      for (Eigen::Index b = 0; b < blocks; ++b) total += Eigen::Map<const Eigen::RowVectorXd>(all.data() + b * dim, dim);
      return total;
    };
    const Eigen::RowVectorXd mean = over_blocks([](auto& sum, const auto& x) { sum += x; }) / double(total_frames);
    const Eigen::RowVectorXd squares = over_blocks([&](auto& sum, const auto& x) { sum += (x - mean).array().square().matrix(); });
    return (squares / double(total_frames)).transpose();
  }

  // Block b's accumulator in `mine` (b one of this process's blocks).
  Accumulator block(Eigen::Index b) { return {shape, mine.data() + (b - first_block) * shape.size()}; }

  // The E-step of blocks [w0, w1) (a wave): phase 1, the log-joints of its frames; phase 2, forward-backward per
  // sequence and per block the chain's sums in sequence order; phase 3, per-block component statistics. Each
  // block's result is the same whatever the waves: tasks are counted from block starts, sequences and blocks
  // are independent.
  void expect_wave(Eigen::Index w0, Eigen::Index w1, const Emissions& emissions, const DensityBound* bound, const Chain& chain,
                   IterationRecord& record, Stopwatch& watch) {
    const detail::SequenceRange wave = detail::sequences_of_blocks(data, local_bounds, w0, w1);
    const std::vector<Eigen::Index> starts(block_starts.begin() + (w0 - first_block), block_starts.begin() + (w1 - first_block));
    std::vector<Eigen::Index> exact_pairs;
    std::vector<double> upper;
    if (bound) {
      if (distances.rows() != data.total_frames() || distances.cols() != model.components()) distances.resize(data.total_frames(), model.components());
      exact_pairs = detail::compute_bounded_log_joint(*bound, emissions, data, wave, starts, distances, log_joint, upper_joint, scratch);
      record.phase_seconds.densities += watch.lap();
      upper = detail::upper_log_likelihoods(chain, model.mixtures, data, wave, upper_joint, scratch);
    } else {
      detail::compute_log_joint(emissions, data, wave, starts, log_joint, scratch, true);
      record.phase_seconds.densities += watch.lap();
    }
    std::vector<detail::SequenceOutcome> outcomes =
        detail::run_forward_backward(chain, model.mixtures, emissions, data, wave, log_joint, &transitions, &initial, scratch);
    if (bound) recompute_loose(wave, emissions, *bound, chain, upper, outcomes, exact_pairs, w0, record);
    for (Eigen::Index b = w0; b < w1; ++b) {
      const Accumulator stats = block(b);
      std::fill(stats.chain_part().begin(), stats.chain_part().end(), 0.0);  // the sums below; phase 3 writes all the rest
      const detail::SequenceRange frames = detail::sequences_of_blocks(data, local_bounds, b, b + 1);
      stats.exact_pairs() = bound ? double(exact_pairs[std::size_t(b - w0)]) : double(frames.frames()) * double(model.components());
      for (Eigen::Index s = local_bounds[std::size_t(b)]; s < local_bounds[std::size_t(b + 1)]; ++s) {
        const detail::SequenceOutcome& o = outcomes[std::size_t(s - wave.first)];
        if (!std::isfinite(o.log_likelihood)) fail("train: sequence {} has zero likelihood under the model", shard.first + s);
        stats.log_likelihood() += o.log_likelihood;
        // A fallback recomputed the sequence's densities exactly: its likelihood is its bound. An upper pass
        // that underflowed on its own leaves no bound (+∞).
        const double u = bound ? upper[std::size_t(s - wave.first)] : o.log_likelihood;
        stats.log_likelihood_bound() += o.fell_back ? o.log_likelihood : std::isnan(u) ? std::numeric_limits<double>::infinity() : u;
        fell_back[std::size_t(s)] = o.fell_back ? 1 : 0;
        stats.fallback_count() += o.fell_back ? 1.0 : 0.0;
        stats.transitions() += transitions[std::size_t(s)];
        stats.initial() += initial[std::size_t(s)];
      }
    }
    record.phase_seconds.forward_backward += watch.lap();
    detail::accumulate_blocks(data, wave, log_joint, shape, options.posterior_threshold, options.update_means ? nullptr : &model.means,
                              local_bounds, w0, w1, mine.data() + (w0 - first_block) * shape.size(),
                              [this]() -> detail::StatisticsScratch& { return scratch.local().statistics; });
    record.phase_seconds.statistics += watch.lap();
  }

  // Bounded densities: every pair of each sequence whose bounds differ by more than kBoundTolerance · (|lower| +
  // frames) recomputed exactly (its distances recorded), and its forward-backward run again; its bound is then its
  // likelihood.
  void recompute_loose(const detail::SequenceRange& wave, const Emissions& emissions, const DensityBound& bound, const Chain& chain,
                       std::vector<double>& upper, std::vector<detail::SequenceOutcome>& outcomes, std::vector<Eigen::Index>& exact_pairs,
                       Eigen::Index w0, IterationRecord& record) {
    std::vector<Eigen::Index> loose;
    for (Eigen::Index s = wave.first; s < wave.last; ++s) {
      const detail::SequenceOutcome& o = outcomes[std::size_t(s - wave.first)];
      const double u = upper[std::size_t(s - wave.first)];
      if (!o.fell_back && !(u - o.log_likelihood <= kBoundTolerance * (std::abs(o.log_likelihood) + double(data.length(s))))) loose.push_back(s);
    }
    if (loose.empty()) return;
    tbb::parallel_for(std::size_t(0), loose.size(), [&](std::size_t i) {
      const Eigen::Index s = loose[i];
      detail::EStepScratch& w = scratch.local();
      auto rows = log_joint.middleRows(data.offset(s) - wave.frame_begin, data.length(s));
      emissions.log_joint(data.sequence(s), rows, w.emissions);
      bound.record_exact(rows, distances.middleRows(data.offset(s), data.length(s)));
      const Eigen::Index one[] = {s};
      detail::forward_backward_group(chain, model.mixtures, emissions, data, wave, one, log_joint, &transitions, &initial, outcomes, w);
      upper[std::size_t(s - wave.first)] = outcomes[std::size_t(s - wave.first)].log_likelihood;
    });
    for (Eigen::Index s : loose) {
      Eigen::Index b = w0;
      while (local_bounds[std::size_t(b + 1)] <= s) ++b;
      exact_pairs[std::size_t(b - w0)] += data.length(s) * model.components();
    }
    record.events.push_back(fmt::format("bounded densities: {} recomputed exactly (the bounds on {} likelihood differed by more than {:g})",
                                        loose.size() == 1 ? "1 sequence" : fmt::format("{} sequences", loose.size()),
                                        loose.size() == 1 ? "its" : "their", kBoundTolerance));
  }

  // Every block's accumulator merged up the fixed tree (across processes: the root broadcast), and the
  // sequences whose scaled recursion underflowed reported (gathered only when the root counts some).
  OwnedAccumulator reduce(IterationRecord& record, Stopwatch& watch) {
    BlockExchange* exchange = options.exchange;
    const detail::Leaf leaf = [this](Eigen::Index b) {
      OwnedAccumulator node(shape);
      const std::span<double> values = block(b).values();
      std::copy(values.begin(), values.end(), node.values.begin());
      return node;
    };
    const bool centred = !options.update_means;
    std::vector<double> fallen;
    for (Eigen::Index s = range.first; s < range.last; ++s)
      if (fell_back[std::size_t(s)]) fallen.push_back(double(shard.first + s));
    OwnedAccumulator root;
    if (exchange) {
      const std::size_t ranks = std::size_t(exchange->ranks());
      exchange->allgather({}, std::vector<std::size_t>(ranks, 0));  // a barrier: the wait for the slowest process
      record.phase_seconds.waiting = watch.lap();
      double bytes = 0.0;
      root = detail::reduce_node(0, tree.blocks, tree, exchange, leaf, shape, centred, bytes);
      if (root.values.empty()) root = OwnedAccumulator(shape);
      exchange->broadcast(root.values, tree.rank_of(0));
      bytes += double(root.values.size()) * sizeof(double);
      if (root.view().fallback_count() > 0.0) {
        const std::vector<double> counts = exchange->allgather(std::vector<double>{double(fallen.size())}, std::vector<std::size_t>(ranks, 1));
        std::vector<std::size_t> owned(ranks);
        for (std::size_t r = 0; r < ranks; ++r) owned[r] = std::size_t(counts[r]);
        fallen = exchange->allgather(fallen, owned);
      }
      record.exchanged_bytes = bytes;
      record.reduced_bytes = double(root.values.size()) * sizeof(double);
      record.phase_seconds.exchange = watch.lap();
    } else {
      root = detail::local_node(0, tree.blocks, leaf, shape, centred);
      record.phase_seconds.statistics += watch.lap();
    }
    for (double sequence : fallen)
      record.events.push_back(fmt::format("sequence {}: scaled recursion underflowed; used the log-domain one", std::int64_t(sequence)));
    return root;
  }

  // The iteration's log-likelihood, its change and whether it fell.
  void judge(double log_likelihood, const ComponentStatistics& stats, IterationRecord& record) {
    record.log_likelihood = log_likelihood;
    record.relative_change = record.iteration == 1 ? 0.0 : (log_likelihood - previous) / std::abs(previous);
    if (precision_changed && record.iteration > 1) {
      record.events.push_back(fmt::format("densities now in {} precision: the change from the previous iteration ({:.3g} relative) "
                                          "mixes precisions and is not judged",
                                          kernels::to_string(options.precision), record.relative_change));
    } else if (record.relative_change < -kLikelihoodSlack) {
      record.decreased = true;
      record.events.push_back(fmt::format("log-likelihood decreased by {:.6g} (relative {:.3g}) from the previous iteration",
                                          previous - log_likelihood, -record.relative_change));
    }
    record.statistics_fraction = double(stats.kept_pairs) / (double(total_frames) * double(model.components()));
    previous = log_likelihood;
    precision_changed = false;
  }
};

BaumWelch::BaumWelch(GmmHmm& model, const SequenceSet& data, const TrainingOptions& options)
    : BaumWelch(model, SequenceShard::whole(data), options) {}

BaumWelch::BaumWelch(GmmHmm& model, SequenceShard data, const TrainingOptions& options) {
  validate(model, "train");
  data.check("train");
  if (data.held.size() > 0) detail::check_data(model, data.held, "train");
  check_trainable(model.states, model.mixtures, data.total_frames(), data.held.size(), data.held.total_frames(), model.dim, "train");
  validate(options.regularization, "train");
  if (!(options.min_occupancy >= 0.0 && std::isfinite(options.min_occupancy)))
    fail("train: the minimum occupancy must be finite and ≥ 0, got {}", options.min_occupancy);
  if (options.max_iterations < 0) fail("train: max_iterations must be ≥ 0, got {}", options.max_iterations);
  validate_block_frames(options.block_frames);
  if (!(options.tolerance >= 0.0 && std::isfinite(options.tolerance))) fail("train: tolerance must be finite and ≥ 0, got {}", options.tolerance);
  if (!(options.posterior_threshold >= 0.0 && options.posterior_threshold < 1.0))
    fail("train: posterior threshold must be in [0, 1), got {}", options.posterior_threshold);
  if (options.bounded_densities) {
    DensityBound::validate(model, options.bound_margin, "train");
    if (options.precision != kernels::Precision::double_precision) fail("train: bounded densities are computed in double precision only");
  }
  state_ = std::make_unique<State>(model, std::move(data), options);
  state_->lower = detail::factor_all(model, state_->events);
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
  state_->distances_valid = false;
  validate(state_->model, "train");
  if (state_->data.size() > 0) detail::check_data(state_->model, state_->data, "train");
  state_->lower = detail::factor_all(state_->model, state_->events);
}

void parse_training_precision(std::string_view text, std::string_view who, TrainingOptions& options) {
  if (text != "double" && text != "single" && text != "mixed")
    fail("{}: unknown precision '{}' (expected double, single or mixed)", who, text);
  options.precision = text == "double" ? kernels::Precision::double_precision : kernels::Precision::single_precision;
  options.finish_in_double = text == "mixed";
}

void BaumWelch::set_precision(kernels::Precision precision) {
  if (precision == state_->options.precision) return;
  state_->options.precision = precision;
  state_->precision_changed = true;
}

IterationRecord BaumWelch::iterate() {
  State& st = *state_;
  GmmHmm& model = st.model;
  IterationRecord record;
  st.arena.execute([&] {
    Stopwatch watch;
    record.iteration = ++st.iteration;
    record.events = std::move(st.events);
    st.events.clear();
    // E-step, wave by wave of statistics blocks (the log-joints and posteriors held are those of one wave).
    const Emissions emissions(model, st.lower, st.options.density, st.options.precision);
    std::optional<DensityBound> bound;
    if (st.options.bounded_densities) {
      bound.emplace(model, st.lower, st.previous_means, st.distances_valid ? std::span<const Eigen::MatrixXd>(st.previous_lower)
                                                                           : std::span<const Eigen::MatrixXd>(), st.options.bound_margin);
      st.previous_means = model.means;
      st.previous_lower = st.lower;
      st.distances_valid = false;  // until every wave has recorded this model's (an exception leaves none)
    }
    const Chain chain = make_chain(model);
    record.density = emissions.form();
    record.precision = st.options.precision;
    for (Eigen::Index w0 = st.first_block; w0 < st.last_block; w0 += st.wave_blocks)
      st.expect_wave(w0, std::min(st.last_block, w0 + st.wave_blocks), emissions, bound ? &*bound : nullptr, chain, record, watch);
    st.distances_valid = bound.has_value();
    // The blocks reduced up the tree; the iteration judged on the root.
    OwnedAccumulator root_memory = st.reduce(record, watch);
    const Accumulator root = root_memory.view();
    const Eigen::MatrixXd transition_total = root.transitions();
    const Eigen::VectorXd initial_total = root.initial();
    const ComponentStatistics stats = root.finish();
    st.judge(root.log_likelihood(), stats, record);
    record.exact_fraction = root.exact_pairs() / (double(st.total_frames) * double(model.components()));
    record.log_likelihood_bound = root.log_likelihood_bound();
    record.bounded = bound.has_value();
    if (st.expectation) {  // expectation(): the caller does the M-step
      *st.expectation = {root.log_likelihood(), initial_total, transition_total, stats};
      record.seconds = seconds_since(watch.start);
      return;
    }
    // M-step, and the factors the next E-step needs.
    detail::maximize(model, stats, transition_total, initial_total, st.variance, st.options, st.events);
    st.lower = detail::factor_all(model, st.events);
    record.phase_seconds.maximization = watch.lap();
    record.seconds = seconds_since(watch.start);
  });
  return record;
}

TrainingReport train(GmmHmm& model, const SequenceSet& data, const TrainingOptions& options,
                     const IterationCallback& on_iteration) {
  return train(model, SequenceShard::whole(data), options, on_iteration);
}

TrainingReport train(GmmHmm& model, SequenceShard data, const TrainingOptions& options, const IterationCallback& on_iteration) {
  const auto start = std::chrono::steady_clock::now();
  BaumWelch trainer(model, std::move(data), options);
  TrainingReport report;
  // finish_in_double: single until the tolerance is met, the likelihood falls (single precision's rounding
  // has reached the change) or two iterations are left; then double, converged only on a double iteration
  // judged against a double one.
  const bool mixed = options.finish_in_double && options.precision == kernels::Precision::single_precision;
  int double_iterations = 0;
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    if (mixed && double_iterations == 0 && iteration >= options.max_iterations - 1)
      trainer.set_precision(kernels::Precision::double_precision);
    report.iterations.push_back(trainer.iterate());
    const IterationRecord& record = report.iterations.back();
    if (on_iteration) on_iteration(record);
    report.decreases += record.decreased;
    const bool in_double = record.precision == kernels::Precision::double_precision;
    double_iterations += mixed && in_double;
    const bool met = iteration > 1 && !record.decreased && record.relative_change < options.tolerance;
    if (mixed && !in_double) {
      if (met || record.decreased) trainer.set_precision(kernels::Precision::double_precision);
      continue;
    }
    if (met && (!mixed || double_iterations >= 2)) {
      report.converged = true;
      break;
    }
  }
  report.seconds = seconds_since(start);
  return report;
}

}  // namespace avmap::hmm
