// Streaming synthesis on one thread (avmap stream): the real-time factor of
// the fixed-lag synthesizer for the model sizes of Fu et al. 2005 Table II
// (D = 10: LDA; D = 36: LPC with context; 4 visual dimensions), for lags of
// 0, 6 (100 ms at 60 frames/s) and 30 frames, over the paper's test-set size
// (15 sentences × 180 frames at 60 frames/s = 45 s of audio); and of the
// per-frame front end (16 kHz, the default settings) on 45 s of speech-like
// audio. real_time_factor = seconds of audio per second of computing. The
// algorithmic latency of each lag, with the front end's pitch look-ahead at
// the lag, its ±5-frame context and its analysis window:
// latency_ms = (2·lag + 5)/60 s + window.
//   bench_stream --benchmark_format=json
#include "avmap/features/audio_features.hpp"
#include "avmap/hmm/streaming.hpp"
#include "mapper_setup.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>

using namespace avmap;
using namespace avmap::hmm;

namespace {
constexpr double kFrameRate = 60.0;

double window_seconds() {
  const features::AudioFeatureOptions o;
  return double(features::FrameAnalyzer(16000.0, o).lookahead()) / 16000.0;
}

void stream(benchmark::State& state, MappingMethod method) {
  const int audio_dim = int(state.range(0)), n = int(state.range(1)), m = int(state.range(2)), lag = int(state.range(3));
  const bench::MapperSetup& s = bench::mapper_setup(audio_dim, n, m);
  const CrossModalHmm& mapper = s.of(method);
  const Eigen::Index frames = s.test_audio.total_frames();
  long iterations = 0, windows = 0;
  for (auto _ : state) {
    iterations = windows = 0;
    for (Eigen::Index q = 0; q < s.test_audio.size(); ++q) {
      StreamingSynthesizer synthesizer(mapper, lag);
      const auto audio = s.test_audio.sequence(q);
      for (Eigen::Index t = 0; t < audio.rows(); ++t) {
        synthesizer.push({audio.row(t).data(), std::size_t(audio.cols())});
        benchmark::DoNotOptimize(synthesizer.take());
      }
      synthesizer.finish();
      benchmark::DoNotOptimize(synthesizer.take());
      iterations += synthesizer.hmmi_iterations();
      windows += synthesizer.hmmi_windows();
    }
  }
  state.counters["real_time_factor"] = benchmark::Counter(double(frames) / kFrameRate, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["latency_ms"] = 1000.0 * ((2.0 * lag + 5.0) / kFrameRate + window_seconds());
  if (refines(method)) state.counters["hmmi_iterations_per_window"] = windows ? double(iterations) / double(windows) : 0.0;
}

void sizes(benchmark::internal::Benchmark* b) {
  for (int audio : {10, 36})
    for (auto [n, m] : {std::pair{5, 1}, {12, 2}, {24, 1}, {24, 4}, {48, 8}})
      for (int lag : {0, 6, 30}) b->Args({audio, n, m, lag});
  b->ArgNames({"D", "N", "M", "lag"})->Unit(benchmark::kMillisecond)->UseRealTime();
}

// The front end, frame by frame, on 45 s of a vowel-like buzz with noise at 16 kHz.
void front_end(benchmark::State& state) {
  const double rate = 16000.0;
  const auto n = std::size_t(45.0 * rate);
  std::vector<double> x(n);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise;
  double phase = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    phase += 2.0 * std::numbers::pi * (120.0 + 20.0 * std::sin(double(i) / rate)) / rate;
    x[i] = 0.2 * std::sin(phase) + 0.1 * std::sin(2 * phase) + 0.01 * noise(rng);
  }
  const features::AudioFeatureOptions o;
  features::FrameAnalyzer analyzer(rate, o);
  const Eigen::Index frames = features::frame_count(n, rate, kFrameRate);
  for (auto _ : state)
    for (Eigen::Index k = 0; k < frames; ++k) benchmark::DoNotOptimize(analyzer.analyze(x, 0, k, nullptr).mfcc.data());
  state.counters["real_time_factor"] = benchmark::Counter(45.0, benchmark::Counter::kIsIterationInvariantRate);
}
}  // namespace

BENCHMARK_CAPTURE(stream, rhmm, MappingMethod::rhmm)->Apply(sizes);
BENCHMARK_CAPTURE(stream, lms, MappingMethod::lms)->Apply(sizes);
BENCHMARK_CAPTURE(stream, hmmi, MappingMethod::hmmi)->Apply(sizes);
BENCHMARK_CAPTURE(stream, lms_mlpg, MappingMethod::lms_mlpg)->Apply(sizes);
BENCHMARK_CAPTURE(stream, hmmi_mlpg, MappingMethod::hmmi_mlpg)->Apply(sizes);
BENCHMARK(front_end)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
