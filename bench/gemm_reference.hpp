// The machine's own ceiling, measured in the same run: Eigen's double GEMM
// rate with a given number of threads (each thread multiplies its own pair
// of n×n matrices, all at once), median of several repetitions.
#pragma once

#include <benchmark/benchmark.h>

#include <string>

namespace avmap::bench {

// flop/s; cached per thread count for the life of the process.
double gemm_rate(int threads);

// Sets the GFLOPS, of_gemm and of_peak (fma_peak.hpp) counters from flops done per iteration of
// `state`, and a nominal_GFLOPS counter when a nominal count is given.
void set_rate_counters(benchmark::State& state, double flops_per_iteration, int threads,
                       double nominal_flops_per_iteration = 0.0);

// The GEMM rates themselves, reported as benchmarks "GEMM/threads:N" (with of_peak), and the FMA peaks.
void register_gemm_benchmarks(int max_threads);

}  // namespace avmap::bench
