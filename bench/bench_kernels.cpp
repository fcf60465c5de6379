// Kernel benchmarks: the batched log-density kernels (Cholesky, natural,
// diagonal), the SIMD span kernels and multiply_packed beside Eigen's GEMM on the densities' shapes,
// each next to the same run's GEMM rate.
//   bench_kernels --benchmark_format=json
#include "avmap/kernels/gaussian.hpp"
#include "avmap/kernels/simd.hpp"
#include "fma_peak.hpp"
#include "gemm_reference.hpp"

#include <Eigen/Cholesky>
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

using namespace avmap;
using namespace avmap::kernels;

namespace {
constexpr Eigen::Index kFrames = 2048;

struct Problem {
  Eigen::MatrixXd means;
  std::vector<Eigen::MatrixXd> lower;
  Eigen::MatrixXd variances;
  RowMatrix frames;
};

Problem make_problem(int d, int k) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> normal;
  Problem p;
  p.means.resize(d, k);
  p.variances.resize(d, k);
  for (int j = 0; j < k; ++j) {
    Eigen::MatrixXd b(d, d);
    for (int r = 0; r < d; ++r) {
      p.means(r, j) = normal(rng);
      for (int c = 0; c < d; ++c) b(r, c) = 0.3 * normal(rng);
    }
    const Eigen::MatrixXd u = b * b.transpose() + Eigen::MatrixXd::Identity(d, d);
    p.lower.emplace_back(Eigen::LLT<Eigen::MatrixXd>(u).matrixL());
    p.variances.col(j) = u.diagonal();
  }
  p.frames.resize(kFrames, d);
  for (Eigen::Index t = 0; t < kFrames; ++t)
    for (int r = 0; r < d; ++r) p.frames(t, r) = normal(rng);
  return p;
}

template <class Cache>
void run(benchmark::State& state, const Cache& cache, const Problem& p, double flops, double nominal) {
  kernels::GaussianScratch w;
  RowMatrix out(kFrames, p.means.cols());
  for (auto _ : state) {
    cache.log_densities(p.frames, out, w);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  bench::set_rate_counters(state, flops, 1, nominal);
  state.counters["frames_per_second"] = benchmark::Counter(double(kFrames), benchmark::Counter::kIsIterationInvariantRate);
}

// Flops counted as executed: Cholesky 2·T·K·d² (the stacked GEMM), natural
// 2·T·K·(1 + d + d(d+1)/2), diagonal 2·T·K·(2d + 1). nominal_* counts every
// form at the Cholesky form's 2·T·K·d².
void log_density_cholesky(benchmark::State& state) {
  const int d = int(state.range(0)), k = int(state.range(1));
  const Problem p = make_problem(d, k);
  const double nominal = 2.0 * kFrames * k * double(d) * d;
  run(state, CholeskyGaussians(p.means, p.lower), p, nominal, nominal);
}

void log_density_natural(benchmark::State& state, Precision precision) {
  const int d = int(state.range(0)), k = int(state.range(1));
  const Problem p = make_problem(d, k);
  const double flops = 2.0 * kFrames * k * double(NaturalGaussians::feature_count(d));
  run(state, NaturalGaussians(p.means, p.lower, precision), p, flops, 2.0 * kFrames * k * double(d) * d);
  // Single precision against its own ceiling: the float FMA rate (twice the lanes).
  if (precision == Precision::single_precision)
    state.counters["of_single_peak"] =
        benchmark::Counter(flops / bench::fma_peak_single(1), benchmark::Counter::kIsIterationInvariantRate);
}

void log_density_diagonal(benchmark::State& state) {
  const int d = int(state.range(0)), k = int(state.range(1));
  const Problem p = make_problem(d, k);
  run(state, DiagonalGaussians(p.means, p.variances), p, 2.0 * kFrames * k * double(2 * d + 1), 0.0);
}

void sizes(benchmark::internal::Benchmark* b) {
  for (int d : {14, 40, 154})
    for (int k : {5, 24, 48, 96, 384}) b->Args({d, k});
  b->ArgNames({"d", "K"})->Unit(benchmark::kMicrosecond);
}

void span_kernel(benchmark::State& state, int which) {
  const std::size_t n = std::size_t(state.range(0));
  std::vector<double> x(n), y(n);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-30.0, 0.0);
  for (auto& v : x) v = u(rng);
  for (auto _ : state) {
    if (which == 0) benchmark::DoNotOptimize(log_sum_exp(x));
    else exp_shifted(x, -1.0, y);
    benchmark::ClobberMemory();
  }
  state.counters["elements_per_second"] = benchmark::Counter(double(n), benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(std::string(target_name(active_target())));
}

// kernels::multiply_packed against Eigen's GEMM on the densities' shapes (a natural-form chunk of 256
// frames × 256 features by K components; LMS-HMM's LPC-sized sentence, 180 × 703 by 384).
RowMatrix random_matrix(Eigen::Index rows, Eigen::Index cols) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  RowMatrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

void product(benchmark::State& state, bool packed) {
  const Eigen::Index m = state.range(0), k = state.range(1), n = state.range(2);
  const RowMatrix a = random_matrix(m, k), b = random_matrix(k, n);
  RowMatrix c(m, n);
  std::vector<double> panels(packed_size(std::size_t(k), std::size_t(n)));
  pack_panels(b.data(), std::size_t(n), std::size_t(k), std::size_t(n), panels.data());
  for (auto _ : state) {
    if (packed)
      multiply_packed(a.data(), std::size_t(k), std::size_t(m), std::size_t(k), panels.data(), std::size_t(n), c.data(),
                      std::size_t(n), false);
    else
      c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  bench::set_rate_counters(state, 2.0 * double(m) * double(k) * double(n), 1);
}

void product_sizes(benchmark::internal::Benchmark* b) {
  for (int n : {24, 48, 384}) b->Args({256, 256, n});
  b->Args({180, 703, 384});
  b->ArgNames({"rows", "depth", "cols"})->Unit(benchmark::kMicrosecond);
}
}  // namespace

BENCHMARK_CAPTURE(product, packed, true)->Apply(product_sizes);
BENCHMARK_CAPTURE(product, eigen, false)->Apply(product_sizes);
BENCHMARK(log_density_cholesky)->Apply(sizes);
BENCHMARK_CAPTURE(log_density_natural, double, Precision::double_precision)->Apply(sizes);
BENCHMARK_CAPTURE(log_density_natural, single, Precision::single_precision)->Apply(sizes);
BENCHMARK(log_density_diagonal)->Apply(sizes);
BENCHMARK_CAPTURE(span_kernel, log_sum_exp, 0)->Arg(8)->Arg(48)->Arg(1024);
BENCHMARK_CAPTURE(span_kernel, exp_shifted, 1)->Arg(8)->Arg(48)->Arg(1024);

int main(int argc, char** argv) {
  avmap::bench::register_gemm_benchmarks(1);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
