#include "fma_peak.hpp"

#include <immintrin.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <mutex>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace avmap::bench {
namespace {

constexpr long kSteps = 1 << 22;  // per chain and repetition: ~0.1 s on one AVX-512 core
constexpr int kRepetitions = 7;

// 12 independent chains c_i ← c_i · a + b: 12 FMAs in flight covers the latency × throughput of two
// FMA ports. Returns the flops done (2 per lane per FMA).
__attribute__((target("avx512f"))) double chains_avx512(long steps, double* sink) {
  __m512d c[12];
  for (int i = 0; i < 12; ++i) c[i] = _mm512_set1_pd(1.0 + 1e-3 * i);
  const __m512d a = _mm512_set1_pd(0.9999999), b = _mm512_set1_pd(1e-7);
  for (long s = 0; s < steps; ++s)
    for (int i = 0; i < 12; ++i) c[i] = _mm512_fmadd_pd(c[i], a, b);
  __m512d total = c[0];
  for (int i = 1; i < 12; ++i) total = _mm512_add_pd(total, c[i]);
  alignas(64) double lanes[8];
  _mm512_store_pd(lanes, total);
  *sink = lanes[0] + lanes[1] + lanes[2] + lanes[3] + lanes[4] + lanes[5] + lanes[6] + lanes[7];
  return 2.0 * 8 * 12 * double(steps);
}

__attribute__((target("avx2,fma"))) double chains_avx2(long steps, double* sink) {
  __m256d c[12];
  for (int i = 0; i < 12; ++i) c[i] = _mm256_set1_pd(1.0 + 1e-3 * i);
  const __m256d a = _mm256_set1_pd(0.9999999), b = _mm256_set1_pd(1e-7);
  for (long s = 0; s < steps; ++s)
    for (int i = 0; i < 12; ++i) c[i] = _mm256_fmadd_pd(c[i], a, b);
  __m256d total = c[0];
  for (int i = 1; i < 12; ++i) total = _mm256_add_pd(total, c[i]);
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, total);
  *sink = lanes[0] + lanes[1] + lanes[2] + lanes[3];
  return 2.0 * 4 * 12 * double(steps);
}

double chains_sse2(long steps, double* sink) {
  __m128d c[12];
  for (int i = 0; i < 12; ++i) c[i] = _mm_set1_pd(1.0 + 1e-3 * i);
  const __m128d a = _mm_set1_pd(0.9999999), b = _mm_set1_pd(1e-7);
  for (long s = 0; s < steps; ++s)
    for (int i = 0; i < 12; ++i) c[i] = _mm_add_pd(_mm_mul_pd(c[i], a), b);
  __m128d total = c[0];
  for (int i = 1; i < 12; ++i) total = _mm_add_pd(total, c[i]);
  alignas(16) double lanes[2];
  _mm_store_pd(lanes, total);
  *sink = lanes[0] + lanes[1];
  return 2.0 * 2 * 12 * double(steps);
}

// The same chains in single precision: twice the lanes per register.
__attribute__((target("avx512f"))) double chains_avx512_single(long steps, double* sink) {
  __m512 c[12];
  for (int i = 0; i < 12; ++i) c[i] = _mm512_set1_ps(1.0f + 1e-3f * float(i));
  const __m512 a = _mm512_set1_ps(0.9999f), b = _mm512_set1_ps(1e-4f);
  for (long s = 0; s < steps; ++s)
    for (int i = 0; i < 12; ++i) c[i] = _mm512_fmadd_ps(c[i], a, b);
  __m512 total = c[0];
  for (int i = 1; i < 12; ++i) total = _mm512_add_ps(total, c[i]);
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, total);
  double sum = 0.0;
  for (float v : lanes) sum += double(v);
  *sink = sum;
  return 2.0 * 16 * 12 * double(steps);
}

__attribute__((target("avx2,fma"))) double chains_avx2_single(long steps, double* sink) {
  __m256 c[12];
  for (int i = 0; i < 12; ++i) c[i] = _mm256_set1_ps(1.0f + 1e-3f * float(i));
  const __m256 a = _mm256_set1_ps(0.9999f), b = _mm256_set1_ps(1e-4f);
  for (long s = 0; s < steps; ++s)
    for (int i = 0; i < 12; ++i) c[i] = _mm256_fmadd_ps(c[i], a, b);
  __m256 total = c[0];
  for (int i = 1; i < 12; ++i) total = _mm256_add_ps(total, c[i]);
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, total);
  double sum = 0.0;
  for (float v : lanes) sum += double(v);
  *sink = sum;
  return 2.0 * 8 * 12 * double(steps);
}

double chains_sse2_single(long steps, double* sink) {
  __m128 c[12];
  for (int i = 0; i < 12; ++i) c[i] = _mm_set1_ps(1.0f + 1e-3f * float(i));
  const __m128 a = _mm_set1_ps(0.9999f), b = _mm_set1_ps(1e-4f);
  for (long s = 0; s < steps; ++s)
    for (int i = 0; i < 12; ++i) c[i] = _mm_add_ps(_mm_mul_ps(c[i], a), b);
  __m128 total = c[0];
  for (int i = 1; i < 12; ++i) total = _mm_add_ps(total, c[i]);
  alignas(16) float lanes[4];
  _mm_store_ps(lanes, total);
  *sink = double(lanes[0]) + lanes[1] + lanes[2] + lanes[3];
  return 2.0 * 4 * 12 * double(steps);
}

double chains(kernels::SimdTarget target, bool single, long steps, double* sink) {
  switch (target) {
    case kernels::SimdTarget::avx512: return single ? chains_avx512_single(steps, sink) : chains_avx512(steps, sink);
    case kernels::SimdTarget::avx2: return single ? chains_avx2_single(steps, sink) : chains_avx2(steps, sink);
    case kernels::SimdTarget::sse2: break;
  }
  return single ? chains_sse2_single(steps, sink) : chains_sse2(steps, sink);
}

double measure(int threads, kernels::SimdTarget target, bool single) {
  tbb::task_arena arena(threads);
  std::vector<double> sinks(std::size_t(threads) * 8, 0.0), rates;
  for (int r = 0; r < kRepetitions + 1; ++r) {
    std::vector<double> flops(std::size_t(threads), 0.0);
    const auto start = std::chrono::steady_clock::now();
    arena.execute([&] {
      tbb::parallel_for(0, threads, [&](int i) { flops[std::size_t(i)] = chains(target, single, kSteps, &sinks[std::size_t(i) * 8]); },
                        tbb::simple_partitioner());
    });
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    double total = 0.0;
    for (double f : flops) total += f;
    if (r > 0) rates.push_back(total / seconds);  // the first run warms up (and lets AVX-512 clocks settle)
  }
  benchmark::DoNotOptimize(sinks.data());
  std::sort(rates.begin(), rates.end());
  return rates[rates.size() / 2];
}

}  // namespace

double fma_peak(int threads, kernels::SimdTarget target, bool single) {
  static std::mutex mutex;
  static std::map<std::tuple<int, kernels::SimdTarget, bool>, double> cache;
  std::lock_guard<std::mutex> lock(mutex);
  const std::tuple key{threads, target, single};
  auto it = cache.find(key);
  if (it == cache.end()) it = cache.emplace(key, measure(threads, target, single)).first;
  return it->second;
}

double fma_peak(int threads) { return fma_peak(threads, kernels::active_target()); }
double fma_peak_single(int threads) { return fma_peak(threads, kernels::active_target(), true); }

void set_peak_counters(benchmark::State& state, double flops_per_iteration, int threads, const char* name) {
  using benchmark::Counter;
  const double peak = fma_peak(threads);
  const std::string key = name ? std::string("of_peak_") + name : std::string("of_peak");
  state.counters[key] = Counter(flops_per_iteration / peak, Counter::kIsIterationInvariantRate);
  state.counters["peak_GFLOPS"] = peak * 1e-9;
}

void set_phase_peak(benchmark::State& state, const char* name, double flops, double seconds, int threads) {
  state.counters[std::string("of_peak_") + name] = seconds > 0.0 ? flops / seconds / fma_peak(threads) : 0.0;
  state.counters[std::string("GFLOP_") + name] = flops * 1e-9;
}

void register_peak_benchmarks(int max_threads) {
  for (auto target : {kernels::SimdTarget::sse2, kernels::SimdTarget::avx2, kernels::SimdTarget::avx512}) {
    if (!kernels::target_available(target)) continue;
    for (int t = 1; t <= max_threads; ++t) {
      const std::string name = "FMA_peak/" + std::string(kernels::target_name(target)) + "/threads:" + std::to_string(t);
      benchmark::RegisterBenchmark(name.c_str(), [t, target](benchmark::State& state) {
        for (auto _ : state) benchmark::DoNotOptimize(fma_peak(t, target));
        state.counters["GFLOPS"] = fma_peak(t, target) * 1e-9;
        state.counters["single_GFLOPS"] = fma_peak(t, target, true) * 1e-9;
        state.counters["active"] = target == kernels::active_target() ? 1.0 : 0.0;
      })->Iterations(1);
    }
  }
}

}  // namespace avmap::bench
