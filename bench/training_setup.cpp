#include "training_setup.hpp"

#include "avmap/hmm/initialize.hpp"
#include "avmap/hmm/sample.hpp"
#include "fma_peak.hpp"
#include "gemm_reference.hpp"
#include "random_model.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <tuple>

namespace avmap::bench {

const TrainingSetup& training_setup(int sequences, int length, int d, int n, int m) {
  static std::map<std::tuple<int, int, int, int, int>, std::unique_ptr<TrainingSetup>> cache;
  auto& slot = cache[{sequences, length, d, n, m}];
  if (!slot) {
    std::mt19937_64 rng(std::uint64_t(d * 1000 + n * 10 + m));
    const hmm::GmmHmm truth = random_model(n, m, d, 2.0, rng);
    RowMatrix frames(Eigen::Index(sequences) * length, d);
    for (int s = 0; s < sequences; ++s) frames.middleRows(Eigen::Index(s) * length, length) = hmm::sample(truth, length, rng).frames;
    hmm::SequenceSet data(std::move(frames), std::vector<Eigen::Index>(std::size_t(sequences), length));
    hmm::GmmHmm start = hmm::initialize_model(data, n, m, hmm::CovarianceType::full, hmm::Topology::ergodic, {.seed = 1});
    slot = std::make_unique<TrainingSetup>(TrainingSetup{std::move(data), std::move(start)});
  }
  return *slot;
}

namespace {
void time_with(benchmark::State& state, const TrainingSetup& s, int threads, const hmm::TrainingOptions& options);
}

void time_iteration(benchmark::State& state, const TrainingSetup& s, int threads, kernels::Precision precision) {
  hmm::TrainingOptions options;
  options.threads = threads;
  options.precision = precision;
  time_with(state, s, threads, options);
}

void time_bounded_iteration(benchmark::State& state, const TrainingSetup& s, int threads) {
  hmm::TrainingOptions options;
  options.threads = threads;
  hmm::GmmHmm reference_model = s.start;
  hmm::BaumWelch reference(reference_model, s.data, options);
  reference.iterate();
  const double exact = reference.iterate().log_likelihood;
  options.bounded_densities = true;
  time_with(state, s, threads, options);
  const double lower = state.counters["log_likelihood"], upper = state.counters["log_likelihood_bound"];
  state.counters.erase("log_likelihood");
  state.counters.erase("log_likelihood_bound");
  state.counters["bound_gap"] = (upper - lower) / std::abs(lower);
  state.counters["deviation"] = std::abs(lower - exact) / std::abs(exact);
  state.SetLabel("bounded");
}

namespace {
void time_with(benchmark::State& state, const TrainingSetup& s, int threads, const hmm::TrainingOptions& options) {
  const kernels::Precision precision = options.precision;
  hmm::GmmHmm model = s.start;
  hmm::BaumWelch trainer(model, s.data, options);
  trainer.iterate();
  const hmm::GmmHmm snapshot = model;  // every timed iteration starts from this model
  hmm::IterationRecord last;
  hmm::IterationRecord::PhaseSeconds phases;
  for (auto _ : state) {
    state.PauseTiming();
    // Bounded densities carry their bounds from the iteration before: it is run (untimed) from the start model,
    // which leaves the snapshot's model.
    model = options.bounded_densities ? s.start : snapshot;
    trainer.model_changed();
    if (options.bounded_densities) trainer.iterate();
    state.ResumeTiming();
    last = trainer.iterate();
    phases.densities += last.phase_seconds.densities;
    phases.forward_backward += last.phase_seconds.forward_backward;
    phases.statistics += last.phase_seconds.statistics;
    phases.maximization += last.phase_seconds.maximization;
  }
  const double frames = double(s.data.total_frames());
  const double nominal = 3.0 * frames * s.start.states * s.start.mixtures * double(s.start.dim) * s.start.dim;
  set_rate_counters(state, nominal, threads);
  state.counters["frames_per_second"] = benchmark::Counter(frames, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["statistics_fraction"] = last.statistics_fraction;
  const double count = double(state.iterations());
  state.counters["s_densities"] = phases.densities / count;
  state.counters["s_forward_backward"] = phases.forward_backward / count;
  state.counters["s_statistics"] = phases.statistics / count;
  state.counters["s_maximization"] = phases.maximization / count;
  // Executed flops per phase over the same run's FMA peak (fma_peak.hpp), beside of_gemm's nominal count:
  //   densities         natural 2·T·K·(1 + d + d(d+1)/2), Cholesky 2·T·K·d² (the stacked GEMM);
  //   forward-backward  6·T·N² (the N×N products forward, backward and for the transition counts);
  //   statistics        the kept (frame, component) pairs' 2d + d(d+1) (Σγx and the upper triangle of Σγxxᵀ);
  //   M-step            K·(4/3)·d³ (a Cholesky factorisation and the inverse per component).
  const double n = s.start.states, k = double(s.start.states) * s.start.mixtures, d = s.start.dim;
  //   bounded           the exact pairs' triangular whitening, d² + 3d each (the bounds' few flops per pair and
  //                     the M-step's eigenvalues for them not counted).
  const double densities = options.bounded_densities ? last.exact_fraction * frames * k * (d * d + 3.0 * d)
                           : last.density == hmm::DensityForm::cholesky ? 2.0 * frames * k * d * d
                                                                       : 2.0 * frames * k * (1.0 + d + d * (d + 1.0) / 2.0);
  const double forward_backward = 6.0 * frames * n * n;
  const double statistics = last.statistics_fraction * frames * k * (2.0 * d + d * (d + 1.0));
  const double maximization = k * 4.0 / 3.0 * d * d * d;
  set_phase_peak(state, "densities", densities, phases.densities / count, threads);
  set_phase_peak(state, "forward_backward", forward_backward, phases.forward_backward / count, threads);
  set_phase_peak(state, "statistics", statistics, phases.statistics / count, threads);
  set_phase_peak(state, "maximization", maximization, phases.maximization / count, threads);
  set_peak_counters(state, densities + forward_backward + statistics + maximization, threads, "iteration");
  state.SetLabel(std::string(hmm::to_string(last.density)) + (precision == kernels::Precision::single_precision ? "/single" : ""));
  if (options.bounded_densities) {
    state.counters["exact_fraction"] = last.exact_fraction;
    state.counters["log_likelihood"] = last.log_likelihood;
    state.counters["log_likelihood_bound"] = last.log_likelihood_bound;
  }
}
}  // namespace

}  // namespace avmap::bench
