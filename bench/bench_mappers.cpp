// Synthesis time of the three mappers on the paper's test-set size (15
// sentences × 180 frames) for the model sizes of Fu et al. 2005 Table II,
// with LDA-sized (10) and LPC-with-context-sized (36) audio and 4 visual
// dimensions. Mappers are trained (10 Baum-Welch iterations) on 240 × 180
// frames sampled from a random joint HMM of the same size. Mappers are
// prepared (train_mapper does it: factorisations, regressions and HMMI's
// joint precisions are computed once, not per sentence).
//   bench_mappers --benchmark_format=json
#include "avmap/hmm/cross_modal.hpp"
#include "avmap/hmm/sample.hpp"
#include "random_model.hpp"

#include <benchmark/benchmark.h>

#include <map>
#include <memory>
#include <random>
#include <tuple>

using namespace avmap;
using namespace avmap::hmm;

namespace {
constexpr int kVisual = 4;

struct Setup {
  CrossModalHmm rhmm, lms, hmmi;
  SequenceSet test_audio;
  std::vector<RowMatrix> lms_outputs;
};

SequenceSet sample_set(const GmmHmm& truth, int sequences, int length, int first, int count, std::mt19937_64& rng) {
  RowMatrix frames(Eigen::Index(sequences) * length, count);
  for (int s = 0; s < sequences; ++s)
    frames.middleRows(Eigen::Index(s) * length, length) = sample(truth, length, rng).frames.middleCols(first, count);
  return SequenceSet(std::move(frames), std::vector<Eigen::Index>(std::size_t(sequences), length));
}

const Setup& setup(int audio_dim, int n, int m) {
  static std::map<std::tuple<int, int, int>, std::unique_ptr<Setup>> cache;
  auto& slot = cache[{audio_dim, n, m}];
  if (slot) return *slot;
  std::mt19937_64 rng(std::uint64_t(audio_dim * 100 + n * 10 + m));
  const int d = audio_dim + kVisual;
  const GmmHmm truth = bench::random_model(n, m, d, 1.5, rng);
  std::mt19937_64 a_rng(1), v_rng(1);  // same draws for both streams: frame-synchronous pairs
  const SequenceSet train_audio = sample_set(truth, 240, 180, 0, audio_dim, a_rng);
  const SequenceSet train_visual = sample_set(truth, 240, 180, audio_dim, kVisual, v_rng);
  auto s = std::make_unique<Setup>();
  MapperOptions o;
  o.states = n;
  o.mixtures = m;
  o.training.max_iterations = 10;
  o.training.tolerance = 0.0;
  o.method = MappingMethod::rhmm;
  s->rhmm = train_mapper(train_audio, train_visual, o);
  o.method = MappingMethod::lms;
  s->lms = train_mapper(train_audio, train_visual, o);
  s->hmmi = s->lms;
  s->hmmi.method = MappingMethod::hmmi;
  std::mt19937_64 test_rng(2);
  s->test_audio = sample_set(truth, 15, 180, 0, audio_dim, test_rng);
  s->lms_outputs = s->lms.synthesize(s->test_audio, 1);
  slot = std::move(s);
  return *slot;
}

void synthesis(benchmark::State& state, MappingMethod method, bool fine_tuning_only = false) {
  const int audio_dim = int(state.range(0)), n = int(state.range(1)), m = int(state.range(2));
  const int threads = int(state.range(3));
  const Setup& s = setup(audio_dim, n, m);
  double iterations = 0.0;
  for (auto _ : state) {
    if (method == MappingMethod::rhmm) {
      benchmark::DoNotOptimize(s.rhmm.synthesize(s.test_audio, threads));
    } else if (method == MappingMethod::lms) {
      benchmark::DoNotOptimize(s.lms.synthesize(s.test_audio, threads));
    } else if (!fine_tuning_only) {  // HMMI whole: Viterbi, LMS-HMM start, EM (sharing the audio densities)
      benchmark::DoNotOptimize(s.hmmi.synthesize(s.test_audio, threads));
    } else {
      // HMMI fine-tuning alone, from the LMS-HMM outputs (Table II's HMMI*).
      iterations = 0.0;
      for (Eigen::Index q = 0; q < s.test_audio.size(); ++q) {
        const HmmiResult r = s.hmmi.fine_tune(s.test_audio.sequence(q), s.lms_outputs[std::size_t(q)]);
        iterations += r.iterations;
      }
    }
  }
  state.counters["sentences_per_second"] = benchmark::Counter(15.0, benchmark::Counter::kIsIterationInvariantRate);
  if (fine_tuning_only) state.counters["hmmi_iterations_per_sentence"] = iterations / 15.0;
}

void sizes(benchmark::internal::Benchmark* b) {
  for (int audio : {10, 36})
    for (auto [n, m] : {std::pair{5, 1}, {12, 2}, {24, 4}, {48, 8}}) b->Args({audio, n, m, 1});
  b->ArgNames({"D", "N", "M", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();
}
}  // namespace

BENCHMARK_CAPTURE(synthesis, rhmm, MappingMethod::rhmm)->Apply(sizes);
BENCHMARK_CAPTURE(synthesis, lms, MappingMethod::lms)->Apply(sizes);
BENCHMARK_CAPTURE(synthesis, hmmi, MappingMethod::hmmi)->Apply(sizes);
BENCHMARK_CAPTURE(synthesis, hmmi_fine_tuning, MappingMethod::hmmi, true)->Apply(sizes);
BENCHMARK_MAIN();
