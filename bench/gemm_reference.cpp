#include "gemm_reference.hpp"

#include "fma_peak.hpp"

#include <Eigen/Core>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <mutex>
#include <vector>

namespace avmap::bench {
namespace {
constexpr int kSize = 1024;
constexpr int kRepetitions = 7;

double measure(int threads) {
  std::vector<Eigen::MatrixXd> a(std::size_t(threads), Eigen::MatrixXd::Random(kSize, kSize));
  std::vector<Eigen::MatrixXd> b(std::size_t(threads), Eigen::MatrixXd::Random(kSize, kSize));
  std::vector<Eigen::MatrixXd> c(std::size_t(threads), Eigen::MatrixXd::Zero(kSize, kSize));
  tbb::task_arena arena(threads);
  std::vector<double> rates;
  for (int r = 0; r < kRepetitions + 1; ++r) {
    const auto start = std::chrono::steady_clock::now();
    arena.execute([&] {
      tbb::parallel_for(0, threads, [&](int i) { c[std::size_t(i)].noalias() = a[std::size_t(i)] * b[std::size_t(i)]; },
                        tbb::simple_partitioner());
    });
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (r > 0) rates.push_back(2.0 * kSize * kSize * double(kSize) * threads / seconds);  // first run warms up
  }
  std::sort(rates.begin(), rates.end());
  benchmark::DoNotOptimize(c[0](0, 0));
  return rates[rates.size() / 2];
}
}  // namespace

double gemm_rate(int threads) {
  static std::mutex mutex;
  static std::map<int, double> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(threads);
  if (it == cache.end()) it = cache.emplace(threads, measure(threads)).first;
  return it->second;
}

void set_rate_counters(benchmark::State& state, double flops_per_iteration, int threads,
                       double nominal_flops_per_iteration) {
  using benchmark::Counter;
  const double gemm = gemm_rate(threads);
  state.counters["GFLOPS"] = Counter(flops_per_iteration * 1e-9, Counter::kIsIterationInvariantRate);
  // of_gemm = (flops / time) / gemm: an iteration-invariant rate scaled by 1/gemm.
  state.counters["of_gemm"] = Counter(flops_per_iteration / gemm, Counter::kIsIterationInvariantRate);
  state.counters["gemm_GFLOPS"] = gemm * 1e-9;
  set_peak_counters(state, flops_per_iteration, threads);  // of_peak beside of_gemm
  if (nominal_flops_per_iteration > 0.0) {
    state.counters["nominal_GFLOPS"] = Counter(nominal_flops_per_iteration * 1e-9, Counter::kIsIterationInvariantRate);
    state.counters["nominal_of_gemm"] = Counter(nominal_flops_per_iteration / gemm, Counter::kIsIterationInvariantRate);
  }
}

void register_gemm_benchmarks(int max_threads) {
  for (int t = 1; t <= max_threads; ++t) {
    benchmark::RegisterBenchmark(("GEMM/threads:" + std::to_string(t)).c_str(), [t](benchmark::State& state) {
      for (auto _ : state) benchmark::DoNotOptimize(gemm_rate(t));
      state.counters["GFLOPS"] = gemm_rate(t) * 1e-9;
      state.counters["of_gemm"] = 1.0;
      state.counters["of_peak"] = gemm_rate(t) / fma_peak(t);
    })->Iterations(1);
  }
  register_peak_benchmarks(max_threads);
}

}  // namespace avmap::bench
