// Engine benchmarks: forward-backward frames/s, and one Baum-Welch iteration
// on the paper's data size (240 sequences × 180 frames = 43,200 frames),
// each next to the same run's GEMM rate with the same number of threads.
//   bench_hmm --benchmark_format=json
#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/hmm/initialize.hpp"
#include "avmap/hmm/sample.hpp"
#include "gemm_reference.hpp"
#include "random_model.hpp"

#include <Eigen/Dense>
#include <benchmark/benchmark.h>

#include <map>
#include <memory>
#include <random>
#include <tuple>

using namespace avmap;
using namespace avmap::hmm;

namespace {
constexpr int kSequences = 240;
constexpr int kLength = 180;

struct Setup {
  SequenceSet data;
  GmmHmm start;
};

// Data sampled from a random model of the benchmarked size and the k-means
// starting model, built once per (d, N, M).
const Setup& setup(int d, int n, int m) {
  static std::map<std::tuple<int, int, int>, std::unique_ptr<Setup>> cache;
  auto& slot = cache[{d, n, m}];
  if (!slot) {
    std::mt19937_64 rng(std::uint64_t(d * 1000 + n * 10 + m));
    const GmmHmm truth = bench::random_model(n, m, d, 2.0, rng);
    RowMatrix frames(Eigen::Index(kSequences) * kLength, d);
    for (int s = 0; s < kSequences; ++s)
      frames.middleRows(Eigen::Index(s) * kLength, kLength) = sample(truth, kLength, rng).frames;
    SequenceSet data(std::move(frames), std::vector<Eigen::Index>(kSequences, kLength));
    GmmHmm start = initialize_model(data, n, m, CovarianceType::full, Topology::ergodic, {.seed = 1});
    slot = std::make_unique<Setup>(Setup{std::move(data), std::move(start)});
  }
  return *slot;
}

// One steady-state Baum-Welch iteration (E-step, M-step, re-factorisation)
// of a trainer that has already done one, so that first-touch allocation is
// not counted; every repetition restarts from the same model, so that runs
// with 1 and 2 threads time identical work. Nominal flops 3·T·N·M·d² (SPEC §5); GFLOPS and of_gemm count
// those.
void baum_welch_iteration(benchmark::State& state) {
  const int d = int(state.range(0)), n = int(state.range(1)), m = int(state.range(2)), threads = int(state.range(3));
  const Setup& s = setup(d, n, m);
  TrainingOptions options;
  options.threads = threads;
  GmmHmm model = s.start;
  BaumWelch trainer(model, s.data, options);
  trainer.iterate();
  const GmmHmm snapshot = model;  // every timed iteration starts from this model
  IterationRecord last;
  IterationRecord::PhaseSeconds phases;
  for (auto _ : state) {
    state.PauseTiming();
    model = snapshot;
    trainer.model_changed();
    state.ResumeTiming();
    last = trainer.iterate();
    phases.densities += last.phase_seconds.densities;
    phases.forward_backward += last.phase_seconds.forward_backward;
    phases.statistics += last.phase_seconds.statistics;
    phases.maximization += last.phase_seconds.maximization;
  }
  const double frames = double(s.data.total_frames());
  const double nominal = 3.0 * frames * n * m * double(d) * d;
  bench::set_rate_counters(state, nominal, threads);
  state.counters["frames_per_second"] = benchmark::Counter(frames, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["statistics_fraction"] = last.statistics_fraction;
  const double count = double(state.iterations());
  state.counters["s_densities"] = phases.densities / count;
  state.counters["s_forward_backward"] = phases.forward_backward / count;
  state.counters["s_statistics"] = phases.statistics / count;
  state.counters["s_maximization"] = phases.maximization / count;
  state.SetLabel(std::string(to_string(last.density)));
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
// log-joints (restored before each sequence). Flops counted: 6·T·N² (two
// N×N products per frame and the transition-count GEMM).
void forward_backward_frames(benchmark::State& state) {
  const int n = int(state.range(0));
  std::mt19937_64 rng(5);
  const GmmHmm model = bench::random_model(n, 1, 1, 2.0, rng);
  const Chain chain = make_chain(model);
  std::normal_distribution<double> normal;
  RowMatrix log_joint(kLength, n);
  for (Eigen::Index i = 0; i < log_joint.size(); ++i) log_joint.data()[i] = -3.0 * std::abs(normal(rng));
  RowMatrix work(kLength, n), states(kLength, n);
  Eigen::MatrixXd counts = Eigen::MatrixXd::Zero(n, n);
  Workspace w;
  for (auto _ : state) {
    for (int s = 0; s < kSequences; ++s) {
      work = log_joint;
      benchmark::DoNotOptimize(forward_backward(chain, 1, work, states, counts, w).log_likelihood);
    }
  }
  const double frames = double(kSequences) * kLength;
  bench::set_rate_counters(state, 6.0 * frames * n * double(n), 1);
  state.counters["frames_per_second"] = benchmark::Counter(frames, benchmark::Counter::kIsIterationInvariantRate);
}
}  // namespace

BENCHMARK(forward_backward_frames)->ArgName("N")->Arg(5)->Arg(24)->Arg(48)->Arg(64)->Unit(benchmark::kMillisecond);
BENCHMARK(baum_welch_iteration)->Apply(baum_welch_sizes);

int main(int argc, char** argv) {
  avmap::bench::register_gemm_benchmarks(2);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
