// Engine benchmarks: forward-backward frames/s, and one Baum-Welch iteration
// on the paper's data size (240 sequences × 180 frames = 43,200 frames),
// each next to the same run's GEMM rate with the same number of threads.
//   bench_hmm --benchmark_format=json
#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "gemm_reference.hpp"
#include "random_model.hpp"
#include "training_setup.hpp"

#include <Eigen/Dense>
#include <benchmark/benchmark.h>

#include <random>

using namespace avmap;
using namespace avmap::hmm;

namespace {
constexpr int kSequences = 240;
constexpr int kLength = 180;

void baum_welch_iteration(benchmark::State& state) {
  const int d = int(state.range(0)), n = int(state.range(1)), m = int(state.range(2)), threads = int(state.range(3));
  bench::time_iteration(state, bench::training_setup(kSequences, kLength, d, n, m), threads);
}

// The same iteration with the natural form in single precision (statistics in double).
void baum_welch_iteration_single(benchmark::State& state) {
  const int d = int(state.range(0)), n = int(state.range(1)), m = int(state.range(2)), threads = int(state.range(3));
  bench::time_iteration(state, bench::training_setup(kSequences, kLength, d, n, m), threads, kernels::Precision::single_precision);
}

// The same iteration with bounded densities (density_bound.hpp): exact_fraction, bound_gap, deviation.
void baum_welch_iteration_bounded(benchmark::State& state) {
  const int d = int(state.range(0)), n = int(state.range(1)), m = int(state.range(2)), threads = int(state.range(3));
  bench::time_bounded_iteration(state, bench::training_setup(kSequences, kLength, d, n, m), threads);
}

void baum_welch_single_sizes(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    b->Args({14, 48, 8, threads});
    b->Args({40, 48, 8, threads});
    b->Args({154, 48, 1, threads});
  }
  b->ArgNames({"d", "N", "M", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();
}

void baum_welch_sizes(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    for (int d : {14, 40})
      for (auto [n, m] : {std::pair{5, 1}, {12, 2}, {24, 4}, {48, 8}}) b->Args({d, n, m, threads});
    b->Args({14, 24, 1, threads});
    b->Args({154, 48, 1, threads});
  }
  b->ArgNames({"d", "N", "M", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();
}

// Forward-backward over 240 × 180 frames on one thread, from precomputed
// log-joints (restored before each group), G sequences in lock-step (G = 1:
// one at a time). Flops counted: 6·T·N² (two N×N products per frame and the
// transition counts).
void forward_backward_frames(benchmark::State& state) {
  const int n = int(state.range(0));
  const int group_size = int(state.range(1));
  std::mt19937_64 rng(5);
  const GmmHmm model = bench::random_model(n, 1, 1, 2.0, rng);
  const Chain chain = make_chain(model);
  std::normal_distribution<double> normal;
  RowMatrix log_joint(kLength, n);
  for (Eigen::Index i = 0; i < log_joint.size(); ++i) log_joint.data()[i] = -3.0 * std::abs(normal(rng));
  const auto lanes = static_cast<std::size_t>(group_size);
  std::vector<RowMatrix> work(lanes, RowMatrix(kLength, n));
  std::vector<Eigen::MatrixXd> counts(lanes, Eigen::MatrixXd::Zero(n, n));
  std::vector<Eigen::VectorXd> initial(lanes, Eigen::VectorXd(n));
  std::vector<GroupSequence> group(lanes);
  ForwardBackwardScratch w;
  for (auto _ : state) {
    for (int s = 0; s < kSequences; s += group_size) {
      for (int g = 0; g < group_size; ++g) {
        RowMatrix& rows = work[std::size_t(g)];
        rows = log_joint;
        GroupSequence& sequence = group[std::size_t(g)];
        sequence = GroupSequence::of(rows);
        sequence.initial = initial[std::size_t(g)].data();
        sequence.transition_counts = counts[std::size_t(g)].data();
      }
      forward_backward(chain, 1, std::span<GroupSequence>(group), w);
      benchmark::DoNotOptimize(group[0].result.log_likelihood);
    }
  }
  const double frames = double(kSequences) * kLength;
  bench::set_rate_counters(state, 6.0 * frames * n * double(n), 1);
  state.counters["frames_per_second"] = benchmark::Counter(frames, benchmark::Counter::kIsIterationInvariantRate);
}

// Viterbi over 240 × 180 frames on one thread from precomputed log-joints, G sequences in lock-step
// (hmm::viterbi_group; G = 1: hmm::viterbi, one at a time, what decode ran before). Operations counted: 2·T·N² (an add and a compare per
// transition per frame), as flops.
void viterbi_frames(benchmark::State& state) {
  const int n = int(state.range(0));
  const auto group_size = static_cast<std::size_t>(state.range(1));
  std::mt19937_64 rng(6);
  const GmmHmm model = bench::random_model(n, 1, 1, 2.0, rng);
  const Chain chain = make_chain(model);
  std::normal_distribution<double> normal;
  std::vector<RowMatrix> log_joints(group_size, RowMatrix(kLength, n));
  for (RowMatrix& l : log_joints)
    for (Eigen::Index i = 0; i < l.size(); ++i) l.data()[i] = -3.0 * std::abs(normal(rng));
  for (auto _ : state)
    for (int s = 0; s < kSequences; s += int(group_size)) {
      if (group_size == 1) benchmark::DoNotOptimize(viterbi(chain, 1, log_joints[0]));
      else benchmark::DoNotOptimize(viterbi_group(chain, 1, log_joints));
    }
  const double frames = double(kSequences) * kLength;
  bench::set_rate_counters(state, 2.0 * frames * n * double(n), 1);
  state.counters["frames_per_second"] = benchmark::Counter(frames, benchmark::Counter::kIsIterationInvariantRate);
}
}  // namespace

BENCHMARK(viterbi_frames)->ArgNames({"N", "G"})->ArgsProduct({{5, 24, 48, 64}, {1, 8}})->Unit(benchmark::kMillisecond);
BENCHMARK(forward_backward_frames)->ArgNames({"N", "G"})->ArgsProduct({{5, 24, 48, 64}, {1, 8}})->Unit(benchmark::kMillisecond);
BENCHMARK(baum_welch_iteration)->Apply(baum_welch_sizes);
BENCHMARK(baum_welch_iteration_single)->Apply(baum_welch_single_sizes);
BENCHMARK(baum_welch_iteration_bounded)->Apply(baum_welch_single_sizes);

int main(int argc, char** argv) {
  avmap::bench::register_gemm_benchmarks(2);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
