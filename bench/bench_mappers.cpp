// Synthesis time of the paper's three mappers and the two MLPG ones on the paper's test-set size (15
// sentences × 180 frames) for the model sizes of Fu et al. 2005 Table II,
// with LDA-sized (10) and LPC-with-context-sized (36) audio and 4 visual
// dimensions. Mappers are trained as mapper_setup.hpp says. Mappers are
// prepared (train_mapper does it: factorisations, regressions and HMMI's
// joint precisions are computed once, not per sentence).
//   bench_mappers --benchmark_format=json
#include "avmap/hmm/cross_modal.hpp"
#include "mapper_setup.hpp"

#include <benchmark/benchmark.h>


using namespace avmap;
using namespace avmap::hmm;

namespace {
using bench::MapperSetup;
using bench::mapper_setup;

void synthesis(benchmark::State& state, MappingMethod method, bool fine_tuning_only = false) {
  const int audio_dim = int(state.range(0)), n = int(state.range(1)), m = int(state.range(2));
  const int threads = int(state.range(3));
  const MapperSetup& s = mapper_setup(audio_dim, n, m);
  double iterations = 0.0;
  for (auto _ : state) {
    if (!fine_tuning_only) {  // whole synthesis (HMMI: Viterbi, LMS-HMM start, EM, sharing the audio densities)
      benchmark::DoNotOptimize(s.of(method).synthesize(s.test_audio, threads));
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
BENCHMARK_CAPTURE(synthesis, lms_mlpg, MappingMethod::lms_mlpg)->Apply(sizes);
BENCHMARK_CAPTURE(synthesis, hmmi_mlpg, MappingMethod::hmmi_mlpg)->Apply(sizes);
BENCHMARK_MAIN();
