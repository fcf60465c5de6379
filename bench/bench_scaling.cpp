// How one Baum-Welch iteration scales (results/scaling/): time per iteration
// and per phase against the frames T, the states N, the mixtures M, the
// dimension d and the threads, one variable at a time around a base point
// (T = 43,200 in sequences of 180 frames, d = 14, N = 24, M = 1, 1 thread),
// next to the same run's GEMM rate. The cost model (SPEC §5): densities and
// statistics O(T·N·M·d²), forward-backward O(T·N²), the M-step O(N·M·d³).
//   bench_scaling --benchmark_format=json
#include "gemm_reference.hpp"
#include "training_setup.hpp"

#include <benchmark/benchmark.h>

#include <thread>

namespace {

constexpr int kLength = 180;

// Arguments: T, d, N, M, threads.
void iteration(benchmark::State& state) {
  const int frames = int(state.range(0)), d = int(state.range(1)), n = int(state.range(2)), m = int(state.range(3));
  avmap::bench::time_iteration(state, avmap::bench::training_setup(frames / kLength, kLength, d, n, m), int(state.range(4)));
}

void grid(benchmark::internal::Benchmark* b) {
  const int base_t = 43200, base_d = 14, base_n = 24, base_m = 1;
  for (int t : {5400, 10800, 21600, 43200, 86400, 172800}) b->Args({t, base_d, base_n, base_m, 1});
  for (int n : {6, 12, 48, 96}) b->Args({base_t, base_d, n, base_m, 1});
  for (int m : {2, 4, 8}) b->Args({base_t, base_d, base_n, m, 1});
  for (int d : {7, 28, 56, 112}) b->Args({base_t, d, base_n, base_m, 1});
  const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
  for (int threads = 2; threads <= cores; threads *= 2) b->Args({base_t, 40, base_n, 4, threads});
  b->Args({base_t, 40, base_n, 4, 1});
  b->ArgNames({"T", "d", "N", "M", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace

BENCHMARK(iteration)->Apply(grid);

int main(int argc, char** argv) {
  avmap::bench::register_gemm_benchmarks(int(std::max(1u, std::thread::hardware_concurrency())));
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
