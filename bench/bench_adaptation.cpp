// Adapting a mapper to a new voice from 60 s of its audio (issue 26's target: ≤ 2 s on 2 cores):
// CMLLR (full and diagonal; 20 EM iterations at most), MAP of the audio means (τ = 10) and the
// diagonal transform then MAP, MLLR of the means (20 at most) and then of the variances, diagonal CMLLR with 4
// regression classes, on 6,000 frames (60 s at 100 frames/s) drawn from the LMS-HMM
// mapper's audio model of mapper_setup.hpp and distorted by a fixed affine map, for LDA-sized (10)
// and LPC-with-context-sized (36) audio.
//   bench_adaptation --benchmark_format=json
#include "avmap/hmm/cmllr.hpp"
#include "avmap/hmm/mllr.hpp"
#include "avmap/hmm/map_adaptation.hpp"
#include "avmap/hmm/sample.hpp"
#include "mapper_setup.hpp"

#include <benchmark/benchmark.h>

#include <random>

using namespace avmap;
using namespace avmap::hmm;

namespace {

// 30 sequences × 200 frames from the audio model, then x ↦ 1.1 x + 0.2 (a rotation-free "new voice").
SequenceSet new_voice(const GmmHmm& audio) {
  std::mt19937_64 rng(17);
  std::vector<RowMatrix> parts;
  for (int s = 0; s < 30; ++s) parts.push_back((1.1 * sample(audio, 200, rng).frames).array() + 0.2);
  return SequenceSet::concatenate(parts);
}

enum class What { cmllr_full, cmllr_diagonal, map, cmllr_diagonal_map, mllr, mllr_variances, cmllr_diagonal_classes };

void adaptation(benchmark::State& state, What what) {
  const int audio_dim = int(state.range(0)), n = int(state.range(1)), m = int(state.range(2)), threads = int(state.range(3));
  const CrossModalHmm& mapper = bench::mapper_setup(audio_dim, n, m).lms;
  const SequenceSet data = new_voice(mapper.audio);
  CmllrOptions c;
  c.form = what == What::cmllr_full ? TransformForm::full : TransformForm::diagonal;
  c.threads = threads;
  MapOptions p;
  p.threads = threads;
  MllrOptions l;
  l.threads = threads;
  int iterations = 0;
  for (auto _ : state) {
    iterations = 0;
    if (what == What::mllr || what == What::mllr_variances) {
      const MllrResult r = mllr_means(mapper.audio, data, l);
      const CrossModalHmm adapted = with_audio_means(mapper, r.means);
      iterations += r.iterations;
      if (what == What::mllr_variances) {
        const MllrVarianceResult v = mllr_variances(adapted.audio, data, l);
        benchmark::DoNotOptimize(with_audio_variance_transform(adapted, v.transform));
        iterations += v.iterations;
      }
      continue;
    }
    if (what == What::cmllr_diagonal_classes) {
      // 4 regression classes, each needing 4× a diagonal transform's parameters of occupancy.
      const CmllrClassResult r = estimate_cmllr_classes(mapper.audio, data, regression_classes(mapper.audio, 4), c, 8.0 * audio_dim);
      benchmark::DoNotOptimize(with_class_transforms(mapper, r.transforms, r.classes));
      iterations += r.global.iterations + r.iterations;
      continue;
    }
    FeatureTransform t = FeatureTransform::identity(audio_dim);
    if (what != What::map) {
      const CmllrResult r = estimate_cmllr(mapper.audio, data, c);
      t = r.transform;
      iterations += r.iterations;
    }
    if (what == What::map || what == What::cmllr_diagonal_map) {
      const MapResult r = map_means(mapper.audio, t.apply(data), p);
      benchmark::DoNotOptimize(with_audio_means(mapper, r.means));
      iterations += r.iterations;
    }
  }
  state.counters["em_iterations"] = iterations;
  state.counters["frames"] = double(data.total_frames());
}

void sizes(benchmark::internal::Benchmark* b) {
  for (int audio : {10, 36})
    for (auto [n, m] : {std::pair{24, 4}, {48, 8}})
      for (int threads : {1, 2}) b->Args({audio, n, m, threads});
  b->ArgNames({"D", "N", "M", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace

BENCHMARK_CAPTURE(adaptation, cmllr_full, What::cmllr_full)->Apply(sizes);
BENCHMARK_CAPTURE(adaptation, cmllr_diagonal, What::cmllr_diagonal)->Apply(sizes);
BENCHMARK_CAPTURE(adaptation, map, What::map)->Apply(sizes);
BENCHMARK_CAPTURE(adaptation, cmllr_diagonal_map, What::cmllr_diagonal_map)->Apply(sizes);
BENCHMARK_CAPTURE(adaptation, mllr, What::mllr)->Apply(sizes);
BENCHMARK_CAPTURE(adaptation, mllr_variances, What::mllr_variances)->Apply(sizes);
BENCHMARK_CAPTURE(adaptation, cmllr_diagonal_classes, What::cmllr_diagonal_classes)->Apply(sizes);
BENCHMARK_MAIN();
