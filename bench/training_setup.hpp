// The Baum-Welch benchmarks' data and timing, shared by bench_hmm (the
// paper's data size) and bench_scaling (T, N, M, d and threads varied):
// sequences sampled from a random full-covariance model of the benchmarked
// size, and the k-means starting model, built once per size and kept.
#pragma once

#include "avmap/hmm/baum_welch.hpp"

#include <benchmark/benchmark.h>

namespace avmap::bench {

struct TrainingSetup {
  hmm::SequenceSet data;
  hmm::GmmHmm start;
};

const TrainingSetup& training_setup(int sequences, int length, int d, int n, int m);

// One steady-state Baum-Welch iteration (E-step, M-step, re-factorisation)
// of a trainer that has already done one, so that first-touch allocation is
// not counted; every repetition restarts from the same model, so that runs
// with different thread counts time identical work. Counters: nominal flops
// 3·T·N·M·d² (SPEC §5) as GFLOPS and of_gemm, frames_per_second,
// statistics_fraction, and the seconds of each phase (s_densities,
// s_forward_backward, s_statistics, s_maximization); the label is the
// density form, with "/single" for single precision.
void time_iteration(benchmark::State& state, const TrainingSetup& setup, int threads,
                    kernels::Precision precision = kernels::Precision::double_precision);

// The same iteration with bounded densities (TrainingOptions::bounded_densities), label "bounded":
// besides the phase times, exact_fraction (pairs computed), bound_gap (the reported upper bound's
// distance from the log-likelihood, relative) and deviation (the log-likelihood's relative distance
// from the exact iteration's on the same model, whose densities here are the natural form's).
void time_bounded_iteration(benchmark::State& state, const TrainingSetup& setup, int threads);

}  // namespace avmap::bench
