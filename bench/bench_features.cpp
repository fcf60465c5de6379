// Feature-extraction throughput: all audio feature sets (PP, LPC, LSF, MFCC,
// PCBF) of every STEM-E2VA utterance at 60 frames/s from 16 kHz audio, in
// seconds of audio per second, on 1 and 2 threads (TBB over utterances).
// Audio is read and resampled once, outside the timing. vtln_grid: the front end of 60 s of the corpus's
// audio (its first utterances) at VTLN's 21 warps 0.80…1.20, as adapt --adapt-method vtln computes them
// (one analysis, then each warp's filterbanks on the kept spectra).
//   AVMAP_DATA=../shared/data bench_features --benchmark_format=json
#include "avmap/features/audio_features.hpp"
#include "avmap/features/vtln.hpp"
#include "avmap/pipeline/corpus.hpp"

#include <benchmark/benchmark.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cstdlib>
#include <filesystem>

using namespace avmap;

namespace {
struct Corpus {
  std::vector<io::Audio> audio;
  double seconds = 0.0;
};

const Corpus& corpus() {
  static const Corpus c = [] {
    const char* env = std::getenv("AVMAP_DATA");
    const std::filesystem::path root = std::filesystem::path(env ? env : "../shared/data") / "stem-e2va";
    Corpus out;
    for (const auto& u : pipeline::stem_e2va(root).utterances) {
      out.audio.push_back(io::read_audio(u.audio, 16000.0));
      out.seconds += out.audio.back().seconds();
    }
    return out;
  }();
  return c;
}

void all_feature_sets(benchmark::State& state) {
  const int threads = int(state.range(0));
  const Corpus& c = corpus();
  tbb::task_arena arena(threads);
  for (auto _ : state) {
    arena.execute([&] {
      tbb::parallel_for(std::size_t(0), c.audio.size(), [&](std::size_t i) {
        const auto& a = c.audio[i];
        const auto frames = features::frame_count(a.samples.size(), a.sample_rate, 60.0);
        benchmark::DoNotOptimize(features::compute_audio_features(a.samples, a.sample_rate, frames));
      });
    });
  }
  state.counters["audio_seconds_per_second"] = benchmark::Counter(c.seconds, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["utterances"] = double(c.audio.size());
}
void vtln_grid(benchmark::State& state) {
  const Corpus& c = corpus();
  std::vector<const io::Audio*> minute;
  double seconds = 0.0;
  for (const auto& a : c.audio) {
    if (seconds >= 60.0) break;
    minute.push_back(&a);
    seconds += a.seconds();
  }
  const std::vector<double> warps = features::warp_grid(0.80, 1.20, 0.02, "bench");
  for (auto _ : state) {
    for (const io::Audio* a : minute) {
      const features::WarpableAudioFeatures w(a->samples, a->sample_rate, features::frame_count(a->samples.size(), a->sample_rate, 60.0), {});
      for (double warp : warps) benchmark::DoNotOptimize(w.at(warp));
    }
  }
  state.counters["audio_seconds"] = seconds;
  state.counters["warps"] = double(warps.size());
}
}  // namespace

BENCHMARK(vtln_grid)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(all_feature_sets)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
