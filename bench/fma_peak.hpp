// The machine's real ceiling, measured in the same run: the double-precision
// FMA rate of this CPU's widest vector unit (issue 27's yardstick, in place of
// Eigen's GEMM, which runs at a fraction of it). Each thread runs its own loop
// of 12 independent fused multiply-add chains on registers (AVX-512: 8 lanes,
// AVX2: 4; SSE2 has no FMA: a multiply and an add, 2 lanes), all threads at
// once, median of 7 repetitions. The single-precision peak (float lanes, twice
// as many) is measured the same way, for the single-precision kernels.
#pragma once

#include "avmap/kernels/simd.hpp"

#include <benchmark/benchmark.h>

namespace avmap::bench {

// flop/s of `threads` threads on `target` (which must be available), in double or (single) float
// arithmetic; cached per (threads, target, precision).
double fma_peak(int threads, kernels::SimdTarget target, bool single = false);
// On the target the engine's kernels dispatch to, in double and in single precision.
double fma_peak(int threads);
double fma_peak_single(int threads);

// Sets of_peak (flops over time over fma_peak(threads)) and peak_GFLOPS for `flops_per_iteration`
// executed flops; `name` prefixes the counter (of_peak_<name>) when given.
void set_peak_counters(benchmark::State& state, double flops_per_iteration, int threads, const char* name = nullptr);
// A phase: `flops` executed in `seconds` per iteration (not a rate over the benchmark's time).
void set_phase_peak(benchmark::State& state, const char* name, double flops, double seconds, int threads);

// The peaks themselves, reported as benchmarks "FMA_peak/<target>/threads:N".
void register_peak_benchmarks(int max_threads);

}  // namespace avmap::bench
