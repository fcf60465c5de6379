// avmap hmm fit | score | decode, and avmap demo.
#include "commands.hpp"
#include "output.hpp"
#include "regularization_options.hpp"

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/initialize.hpp"
#include "avmap/hmm/sample.hpp"
#include "avmap/io/files.hpp"
#include "avmap/io/model_file.hpp"
#include "avmap/io/sequences_file.hpp"
#include "avmap/pipeline/distributed.hpp"
#include "avmap/pipeline/feature_cache.hpp"
#include "avmap/pipeline/rank_bytes.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numeric>
#include <optional>
#include <random>
#include <string>

#include <unistd.h>

namespace avmap::apps {
namespace {

struct DataOptions {
  std::string data;
  std::string lengths;
  int threads = 0;
  std::string density = "auto";

  // The file opened for reading a part at a time (each rank reads only the sequences it works on).
  io::SequencesFile open() const {
    std::optional<std::filesystem::path> l;
    if (!lengths.empty()) l = lengths;
    return io::SequencesFile(data, l);
  }
};

void add_data_options(CLI::App* command, DataOptions& o) {
  command->add_option("--data", o.data, "Frames: .npz (X, lengths), .npy, or CSV/text (blank line ends a sequence)")->required();
  command->add_option("--lengths", o.lengths, "Sequence lengths: .npy or text of integers");
  add_threads_option(command, o.threads);
  command->add_option("--density", o.density, "Full-covariance kernel: auto | cholesky | natural");
}

void print_iteration(const hmm::IterationRecord& r, const Output& output) {
  if (output.json) {
    nlohmann::json j = {{"iteration", r.iteration},          {"log_likelihood", r.log_likelihood},
                        {"relative_change", change_json(r.iteration, r.relative_change)}, {"seconds", r.seconds},
                        {"statistics_fraction", r.statistics_fraction}, {"density", hmm::to_string(r.density)},
                        {"precision", kernels::to_string(r.precision)},
                        {"phase_seconds", {{"densities", r.phase_seconds.densities},
                                           {"forward_backward", r.phase_seconds.forward_backward},
                                           {"statistics", r.phase_seconds.statistics},
                                           {"waiting", r.phase_seconds.waiting},
                                           {"exchange", r.phase_seconds.exchange},
                                           {"maximization", r.phase_seconds.maximization}}},
                        {"exchanged_bytes", r.exchanged_bytes},
                        {"reduced_bytes", r.reduced_bytes},
                        {"events", r.events}};
    add_bounded_json(j, r);
    std::printf("%s\n", j.dump().c_str());
  } else if (!output.quiet) {
    const std::string change = change_text(r.iteration, r.relative_change);
    std::printf("iter %4d  loglik %.10e  change %s  %8.3f s  stats %5.1f%% of pairs%s%s\n", r.iteration, r.log_likelihood,
                change.c_str(), r.seconds, 100.0 * r.statistics_fraction,
                r.precision == kernels::Precision::single_precision ? "  (single)" : "", bounded_note(r).c_str());
    for (const auto& e : r.events) std::printf("           note: %s\n", e.c_str());
  }
  std::fflush(stdout);
}

struct FitOptions {
  DataOptions data;
  int states = 8;  // as train's
  int mixtures = 1;
  bool sizes_given = false;  // -N or -M on the command line (with --init they must match the model)
  std::string covariance = "full";
  std::string topology = "ergodic";
  int iterations = 100;
  double tolerance = 1e-4;
  std::uint64_t seed = 0;
  std::string init;
  RegularizationOptions regularization;  // --variance-floor is its floor
  double diagonal_prior = 0.0;
  double posterior_threshold = 1e-10;
  std::string precision = "double";
  hmm::TrainingOptions bounded;  // --bounded-densities, --bound-margin
  long long block_frames = hmm::kStatisticsBlockFrames;
  double init_sample_mb = double(hmm::kInitializationSampleBytes) / 1e6;
  std::string out;
};

// The initialisation sample's sequences (hmm::initialization_sample), from every rank's share, on every rank, in
// sequence order.
hmm::SequenceSet gather_sample(pipeline::Processes& processes, const hmm::SequenceShard& shard, const std::vector<Eigen::Index>& pick) {
  const Eigen::Index held_end = shard.first + shard.held.size();
  if (!processes.distributed() && pick.size() == shard.lengths.size()) return shard.held;  // every sequence, held already
  std::vector<RowMatrix> parts;
  if (!processes.distributed()) {
    for (Eigen::Index s : pick) parts.emplace_back(shard.held.sequence(s - shard.first));
  } else {
    std::string mine;
    for (Eigen::Index s : pick)
      if (s >= shard.first && s < held_end) pipeline::detail::put_matrix(mine, shard.held.sequence(s - shard.first));
    for (const std::string& bytes : processes.allgather(mine)) {
      pipeline::detail::ByteReader in{bytes, "fit: the initialisation sample's exchange"};
      while (in.at < bytes.size()) parts.push_back(in.matrix());
    }
  }
  if (parts.size() != pick.size()) fail("fit: the initialisation sample: {} of its {} sequences arrived", parts.size(), pick.size());
  return hmm::SequenceSet::concatenate(parts, "fit: the initialisation sample");
}

void run_fit(const FitOptions& o, const Output& output) {
  io::refuse_output_over_input("fit", o.out, o.data.data, "data");
  io::refuse_output_over_input("fit", o.out, o.data.lengths, "lengths");
  io::refuse_output_over_input("fit", o.out, o.init, "initial model");
  hmm::validate_block_frames(o.block_frames);  // before the blocks are cut to shard the data
  // Under mpirun each rank reads the lengths, then the frames of its own statistics blocks' sequences only (by a
  // seek, from a .npy or an .npz stored as np.savez writes it: io::SequencesFile); nothing gathers them.
  pipeline::Processes& processes = pipeline::Processes::world();
  const io::SequencesFile file = o.data.open();
  const auto [first, last] = hmm::shard_sequences(file.lengths(), Eigen::Index(o.block_frames), processes.rank(), processes.size());
  const hmm::SequenceShard data = file.shard(first, last);
  if (processes.distributed()) {
    // Every rank must train on the same set: its lengths, width and file size agree (the frames are each rank's own).
    std::uint64_t digest = pipeline::fnv1a(
        std::string_view(reinterpret_cast<const char*>(file.lengths().data()), file.lengths().size() * sizeof(Eigen::Index)));
    const std::array<std::uint64_t, 2> shape = {std::uint64_t(file.dim()), std::filesystem::file_size(o.data.data)};
    digest = pipeline::fnv1a(std::string_view(reinterpret_cast<const char*>(shape.data()), sizeof shape), digest);
    processes.agree("the training data", digest,
                    fmt::format("{}: {} frames × {} in {}", o.data.data, file.total_frames(), file.dim(), count_of(std::size_t(file.size()), "sequence")));
  }
  kernels::CovarianceRegularization regularization = o.regularization.resolve("fit");
  regularization.diagonal_prior = o.diagonal_prior;
  hmm::GmmHmm model;
  std::string init_note;
  if (!o.init.empty()) {
    model = io::load_model(o.init);
    if (model.dim != file.dim())
      fail("fit: initial model {} has dimension {}, the data {}", o.init, model.dim, file.dim());
    if (o.sizes_given && (o.states != model.states || o.mixtures != model.mixtures))
      fail("fit: --states {} --mixtures {} differ from the initial model {} (N = {}, M = {}); leave them out with --init", o.states,
           o.mixtures, o.init, model.states, model.mixtures);
    init_note = ", init " + o.init;
  } else {
    if (o.states < 1) fail("fit: --states must be at least 1");
    hmm::InitializationOptions init;
    init.seed = o.seed;
    init.regularization = regularization;
    // k-means on every sequence, or on every k-th of a set beyond kInitializationSampleBytes (the same sample for any
    // number of ranks).
    const std::vector<Eigen::Index> pick =
        hmm::initialization_sample(file.lengths(), file.dim(), 10 * std::int64_t(o.states) * std::int64_t(o.mixtures),
                                   std::size_t(std::min(o.init_sample_mb * 1e6, 1e18)));
    const hmm::SequenceSet sample = gather_sample(processes, data, pick);
    model = hmm::initialize_model(sample, o.states, o.mixtures, hmm::parse_covariance_type(o.covariance, "fit"),
                                  hmm::parse_topology(o.topology, "fit"), init);
    init_note = pick.size() == file.lengths().size()
                    ? fmt::format(", k-means init (seed {})", o.seed)
                    : fmt::format(", k-means init (seed {}) on {} of the sequences ({} frames)", o.seed, pick.size(), sample.total_frames());
  }
  if (!output.quiet && !output.json)
    std::printf("fit: %lld sequences, %lld frames, d=%d; N=%d, M=%d, %s covariance, %s%s\n", (long long)file.size(),
                (long long)file.total_frames(), model.dim, model.states, model.mixtures,
                std::string(hmm::to_string(model.covariance)).c_str(), std::string(hmm::to_string(model.topology)).c_str(),
                init_note.c_str());
  hmm::TrainingOptions options;
  options.max_iterations = o.iterations;
  options.tolerance = o.tolerance;
  options.threads = o.data.threads;
  options.density = hmm::parse_density_form(o.data.density, "fit");
  hmm::parse_training_precision(o.precision, "fit", options);
  options.bounded_densities = o.bounded.bounded_densities;
  options.bound_margin = o.bounded.bound_margin;
  options.block_frames = Eigen::Index(o.block_frames);
  options.regularization = regularization;
  options.posterior_threshold = o.posterior_threshold;
  options.exchange = processes.exchange();
  const hmm::TrainingReport report =
      hmm::train(model, data, options, [&](const hmm::IterationRecord& r) { print_iteration(r, output); });
  // The frames each rank held (the whole set alone).
  std::vector<Eigen::Index> held = {data.held.total_frames()};
  if (processes.distributed()) {
    held.clear();
    for (const std::string& bytes : processes.allgather(std::to_string(data.held.total_frames()))) held.push_back(std::stoll(bytes));
  }
  if (processes.root()) io::save_model(o.out, model);
  const double final_likelihood = report.iterations.empty() ? 0.0 : report.iterations.back().log_likelihood;
  if (output.json) {
    std::printf("%s\n", nlohmann::json({{"model", o.out},
                                        {"iterations", report.iterations.size()},
                                        {"converged", report.converged},
                                        {"log_likelihood", final_likelihood},
                                        {"decreases", report.decreases},
                                        {"ranks", processes.size()},
                                        {"held_frames", held},
                                        {"seconds", report.seconds}})
                            .dump()
                            .c_str());
  } else {
    print_line(fmt::format("fit: {} after {} ({:.3f} s{}{}); log-likelihood {:.10e}; wrote {}",
                           report.converged ? "converged" : "stopped at the iteration cap", count_of(report.iterations.size(), "iteration"),
                           report.seconds, decreases_note(report.decreases, regularization), ranks_note(processes), final_likelihood, o.out));
  }
}

// A sequence's weight in the ranks' shares: its frames.
std::vector<double> sequence_weights(const io::SequencesFile& file) { return {file.lengths().begin(), file.lengths().end()}; }

void run_score(const std::string& model_path, const DataOptions& o, const Output& output) {
  const hmm::GmmHmm model = io::load_model(model_path);
  const io::SequencesFile file = o.open();
  const hmm::DensityForm form = hmm::parse_density_form(o.density, "score");
  // Under mpirun each rank reads and scores its share of the sequences (a sequence's score does not depend on its
  // company).
  std::vector<double> scores(std::size_t(file.size()));
  pipeline::Processes& processes = pipeline::Processes::world();
  pipeline::share_items(
      &processes, sequence_weights(file),
      [&](std::size_t first, std::size_t last) {
        if (first == last) return;
        const auto mine = hmm::score(model, file.read(Eigen::Index(first), Eigen::Index(last)), o.threads, form);
        std::copy(mine.begin(), mine.end(), scores.begin() + std::ptrdiff_t(first));
      },
      [&](std::size_t first, std::size_t last) {
        std::string bytes;
        pipeline::detail::put_values<double>(bytes, std::span(scores).subspan(first, last - first));
        return bytes;
      },
      [&](std::size_t first, std::size_t last, const std::string& bytes) {
        pipeline::detail::ByteReader in{bytes, "score: rank exchange"};
        const auto theirs = in.values<double>();
        if (theirs.size() != last - first) fail("score: rank exchange: {} scores for {} sequences", theirs.size(), last - first);
        std::copy(theirs.begin(), theirs.end(), scores.begin() + std::ptrdiff_t(first));
      });
  if (!processes.root()) return;
  const double total = std::accumulate(scores.begin(), scores.end(), 0.0);
  if (output.json) {
    std::printf("%s\n", nlohmann::json({{"log_likelihoods", scores},
                                        {"total", total},
                                        {"per_frame", total / double(file.total_frames())}})
                            .dump()
                            .c_str());
    return;
  }
  if (!output.quiet)
    for (std::size_t s = 0; s < scores.size(); ++s)
      std::printf("sequence %zu  frames %lld  loglik %.10e\n", s, (long long)file.lengths()[s], scores[s]);
  std::printf("total loglik %.10e over %lld frames (%.6f per frame)\n", total, (long long)file.total_frames(),
              total / double(file.total_frames()));
}

void run_decode(const std::string& model_path, const DataOptions& o, const std::string& out, const Output& output) {
  io::refuse_output_over_input("decode", out, model_path, "model");
  io::refuse_output_over_input("decode", out, o.data, "data");
  const hmm::GmmHmm model = io::load_model(model_path);
  const io::SequencesFile file = o.open();
  const hmm::DensityForm form = hmm::parse_density_form(o.density, "decode");
  // Under mpirun each rank reads and decodes its share of the sequences; rank 0 writes them all.
  std::vector<hmm::ViterbiPath> paths(std::size_t(file.size()));
  pipeline::Processes& processes = pipeline::Processes::world();
  pipeline::share_items(
      &processes, sequence_weights(file),
      [&](std::size_t first, std::size_t last) {
        if (first == last) return;
        auto mine = hmm::decode(model, file.read(Eigen::Index(first), Eigen::Index(last)), o.threads, form);
        std::move(mine.begin(), mine.end(), paths.begin() + std::ptrdiff_t(first));
      },
      [&](std::size_t first, std::size_t last) {
        std::string bytes;
        for (std::size_t s = first; s < last; ++s) {
          const auto& p = paths[s];
          pipeline::detail::put(bytes, &p.log_probability, sizeof p.log_probability);
          pipeline::detail::put_values<std::int32_t>(bytes, p.states);
          pipeline::detail::put_values<std::int32_t>(bytes, p.components);
        }
        return bytes;
      },
      [&](std::size_t first, std::size_t last, const std::string& bytes) {
        pipeline::detail::ByteReader in{bytes, "decode: rank exchange"};
        for (std::size_t s = first; s < last; ++s) {
          auto& p = paths[s];
          in.get(&p.log_probability, sizeof p.log_probability);
          p.states = in.values<std::int32_t>();
          p.components = in.values<std::int32_t>();
          const auto t = std::size_t(file.lengths()[s]);
          if (p.states.size() != t || p.components.size() != t)
            fail("decode: rank exchange: sequence {} has {} frames, the message {} states", s, t, p.states.size());
        }
      });
  if (!processes.root()) return;
  std::string csv = "sequence,frame,state,component\n";
  for (std::size_t s = 0; s < paths.size(); ++s)
    for (std::size_t t = 0; t < paths[s].states.size(); ++t)
      csv += fmt::format("{},{},{},{}\n", s, t, paths[s].states[t], paths[s].components[t]);
  if (out.empty() || out == "-") write_stdout(csv);
  else io::write_file_atomically(out, csv);
  if (!out.empty() && out != "-" && !output.quiet) {
    double total = 0.0;
    for (const auto& p : paths) total += p.log_probability;
    std::printf("decode: %zu sequences; best-path log-probability %.10e; wrote %s\n", paths.size(), total, out.c_str());
  }
}

// The demo: sample from a known HMM, train from k-means, decode, compare.
struct DemoOptions {
  int states = 5;
  int dim = 14;
  int sequences = 240;
  int length = 180;
  int threads = 0;
  std::uint64_t seed = 1;
};

void run_demo(const DemoOptions& o, const Output& output) {
  if (o.states < 2 || o.dim < 1 || o.sequences < 1 || o.length < 2) fail("demo: sizes must be positive (states ≥ 2)");
  std::mt19937_64 rng(o.seed);
  // A known model: well-separated means, random SPD covariances, sticky A.
  hmm::GmmHmm truth = hmm::make_model(o.states, 1, o.dim, hmm::CovarianceType::full, hmm::Topology::ergodic);
  std::normal_distribution<double> normal;
  for (int j = 0; j < o.states; ++j) {
    for (int i = 0; i < o.dim; ++i) truth.means(i, j) = 3.0 * normal(rng);
    Eigen::MatrixXd b(o.dim, o.dim);
    for (int r = 0; r < o.dim; ++r)
      for (int c = 0; c < o.dim; ++c) b(r, c) = 0.3 * normal(rng);
    truth.covariances[std::size_t(j)] = b * b.transpose() + Eigen::MatrixXd::Identity(o.dim, o.dim);
    for (int k = 0; k < o.states; ++k) truth.log_transition(j, k) = std::log(j == k ? 0.9 : 0.1 / (o.states - 1));
  }
  RowMatrix frames(Eigen::Index(o.sequences) * o.length, o.dim);
  std::vector<int> true_states;
  for (int s = 0; s < o.sequences; ++s) {
    const auto seq = hmm::sample(truth, o.length, rng);
    frames.middleRows(Eigen::Index(s) * o.length, o.length) = seq.frames;
    true_states.insert(true_states.end(), seq.states.begin(), seq.states.end());
  }
  const hmm::SequenceSet data(std::move(frames), std::vector<Eigen::Index>(std::size_t(o.sequences), o.length), "demo");
  if (!output.quiet)
    std::printf("demo: %d sequences x %d frames (d=%d) sampled from a known %d-state full-covariance HMM\n", o.sequences,
                o.length, o.dim, o.states);
  hmm::InitializationOptions init;
  init.seed = o.seed;
  hmm::GmmHmm model = hmm::initialize_model(data, o.states, 1, hmm::CovarianceType::full, hmm::Topology::ergodic, init);
  hmm::TrainingOptions options;
  options.threads = o.threads;
  options.tolerance = 1e-7;
  options.max_iterations = 200;
  const auto report = hmm::train(model, data, options, [&](const hmm::IterationRecord& r) { print_iteration(r, output); });
  const auto truth_scores = hmm::score(truth, data, o.threads);
  const auto model_scores = hmm::score(model, data, o.threads);
  const double truth_ll = std::accumulate(truth_scores.begin(), truth_scores.end(), 0.0);
  const double model_ll = std::accumulate(model_scores.begin(), model_scores.end(), 0.0);
  // Decode and match learned states to true ones by majority.
  const auto paths = hmm::decode(model, data, o.threads);
  Eigen::MatrixXd confusion = Eigen::MatrixXd::Zero(o.states, o.states);
  std::size_t f = 0;
  for (const auto& p : paths)
    for (int q : p.states) confusion(q, true_states[f++]) += 1.0;
  double agree = 0.0;
  for (int j = 0; j < o.states; ++j) agree += confusion.row(j).maxCoeff();
  const double accuracy = agree / double(true_states.size());
  if (output.json) {
    std::printf("%s\n", nlohmann::json({{"iterations", report.iterations.size()},
                                        {"converged", report.converged},
                                        {"seconds", report.seconds},
                                        {"log_likelihood_trained", model_ll},
                                        {"log_likelihood_true_model", truth_ll},
                                        {"viterbi_state_agreement", accuracy}})
                            .dump()
                            .c_str());
    return;
  }
  std::printf("demo: Baum-Welch %s after %zu iterations in %.3f s\n", report.converged ? "converged" : "stopped",
              report.iterations.size(), report.seconds);
  std::printf("demo: log-likelihood per frame: trained %.6f, true model %.6f\n", model_ll / double(data.total_frames()),
              truth_ll / double(data.total_frames()));
  std::printf("demo: Viterbi states agree with the true states on %.2f%% of frames\n", 100.0 * accuracy);
}

struct SampleOptions {
  std::string model;
  long long sequences = 100;
  long long length = 500;
  std::uint64_t seed = 0;
  std::string out;
};

// A corpus that needs no recordings (scale tests, results/distributed/memory.sh's kind): sequences drawn from a
// model file, written as X and lengths.
void run_sample(const SampleOptions& o, const Output& output) {
  io::refuse_output_over_input("sample", o.out, o.model, "model");
  const hmm::GmmHmm model = io::load_model(o.model);
  if (o.sequences < 1 || o.length < 1) fail("sample: --sequences and --length must be at least 1, got {} and {}", o.sequences, o.length);
  const double frames = double(o.sequences) * double(o.length);
  // The frames, then their .npz image: twice their bytes, which must fit in this machine's memory.
  const double bytes = 2.0 * 8.0 * frames * double(model.dim);
  const double memory = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
  if (frames > double(hmm::kMaxBlockFrames) || (memory > 0 && bytes > memory))
    fail("sample: {} × {} frames of {} dimensions need about {:.1f} GB to write, more than this machine's {:.1f} GB", o.sequences, o.length,
         model.dim, bytes / 1e9, memory / 1e9);
  std::mt19937_64 rng(o.seed);
  RowMatrix frames_out(Eigen::Index(o.sequences * o.length), model.dim);
  for (long long s = 0; s < o.sequences; ++s)
    frames_out.middleRows(Eigen::Index(s * o.length), Eigen::Index(o.length)) = hmm::sample(model, Eigen::Index(o.length), rng).frames;
  const hmm::SequenceSet set(std::move(frames_out), std::vector<Eigen::Index>(std::size_t(o.sequences), Eigen::Index(o.length)), "sample");
  io::save_sequences(o.out, set);
  if (output.json)
    std::printf("%s\n", nlohmann::json({{"output", o.out}, {"sequences", o.sequences}, {"frames", set.total_frames()}, {"dim", set.dim()}})
                            .dump()
                            .c_str());
  else
    print_line(fmt::format("sample: {} of {} frames ({} frames × {}) from {}; wrote {}", count_of(std::size_t(o.sequences), "sequence"),
                           o.length, set.total_frames(), set.dim(), o.model, o.out));
}

}  // namespace

void add_hmm_commands(CLI::App& app, const Output& output) {
  CLI::App* hmm = app.add_subcommand("hmm", "Train, score and decode a GMM-HMM on numeric sequences");
  hmm->require_subcommand(1);

  auto fit_options = std::make_shared<FitOptions>();
  CLI::App* fit = hmm->add_subcommand("fit", "Baum-Welch training from k-means or from a given model");
  add_data_options(fit, fit_options->data);
  auto given = [fit_options](const std::string&) { fit_options->sizes_given = true; };
  fit->add_option("--states,-N", fit_options->states, "Number of states N (with --init: the model's)")->each(given);
  fit->add_option("--mixtures,-M", fit_options->mixtures, "Gaussians per state M (with --init: the model's)")->check(CLI::PositiveNumber)->each(given);
  fit->add_option("--cov", fit_options->covariance, "Covariance: full | diag");
  fit->add_option("--topology", fit_options->topology, "ergodic | left-to-right");
  fit->add_option("--iterations", fit_options->iterations, "Iteration cap")->check(CLI::NonNegativeNumber);
  fit->add_option("--tol", fit_options->tolerance, "Relative log-likelihood change that counts as converged");
  fit->add_option("--seed", fit_options->seed, "Seed of the k-means++ initialisation");
  fit->add_option("--init", fit_options->init, "Start from this model file instead of k-means");
  fit->add_option("--init-sample-mb", fit_options->init_sample_mb,
                  "k-means starts from every k-th sequence of a set larger than this many MB of frames (default 64; "
                  "the same sample for any number of MPI ranks)")
      ->check(CLI::PositiveNumber);
  add_regularization_options(fit, fit_options->regularization);
  fit->add_option("--diagonal-prior", fit_options->diagonal_prior, "Added to every covariance diagonal (hmmlearn min_covar)");
  fit->add_option("--posterior-threshold", fit_options->posterior_threshold, "Skip statistics where γ ≤ this (0: dense)");
  fit->add_option("--precision", fit_options->precision,
                  "Natural-form densities in double | single (float products; statistics in double) | mixed (single until "
                  "converged, then double until converged again); results/engine/precision.md");
  add_bounded_density_options(fit, fit_options->bounded);
  fit->add_option("--block-frames", fit_options->block_frames,
                  "Frames a statistics block holds at least (default 8192): the unit of work an MPI rank gets; the model's last bits "
                  "change with it, not with the number of ranks");
  fit->add_option("-o,--output", fit_options->out, "Model file to write (.npz)")->required();
  fit->callback([fit_options, &output] { run_fit(*fit_options, output); });

  auto score_data = std::make_shared<DataOptions>();
  auto score_model = std::make_shared<std::string>();
  CLI::App* score = hmm->add_subcommand("score", "Log-likelihood of each sequence");
  score->add_option("--model", *score_model, "Model file")->required();
  add_data_options(score, *score_data);
  score->callback([=, &output] { run_score(*score_model, *score_data, output); });  // every rank: the sequences are shared out

  auto decode_data = std::make_shared<DataOptions>();
  auto decode_model = std::make_shared<std::string>();
  auto decode_out = std::make_shared<std::string>();
  CLI::App* decode = hmm->add_subcommand("decode", "Viterbi state (and mixture) path of each sequence, as CSV");
  decode->add_option("--model", *decode_model, "Model file")->required();
  add_data_options(decode, *decode_data);
  decode->add_option("-o,--output", *decode_out, "CSV file to write (default: standard output)");
  decode->callback([=, &output] { run_decode(*decode_model, *decode_data, *decode_out, output); });  // every rank, as score

  auto sample_options = std::make_shared<SampleOptions>();
  CLI::App* sample = hmm->add_subcommand("sample", "Draw sequences from a model file: a corpus for scale tests that needs no recordings");
  sample->add_option("--model", sample_options->model, "Model file (hmm fit's)")->required();
  sample->add_option("--sequences", sample_options->sequences, "Number of sequences (default 100)");
  sample->add_option("--length", sample_options->length, "Frames per sequence (default 500)");
  sample->add_option("--seed", sample_options->seed, "Random seed (the same seed, the same frames)");
  sample->add_option("-o,--output", sample_options->out, "Sequences file to write (.npz: X, lengths)")->required();
  sample->callback(on_root([sample_options, &output] { run_sample(*sample_options, output); }));
}

void add_demo_command(CLI::App& app, const Output& output) {
  auto o = std::make_shared<DemoOptions>();
  CLI::App* demo = app.add_subcommand("demo", "Train on data sampled from a known HMM and check what is recovered");
  demo->add_option("--states", o->states, "States of the true model");
  demo->add_option("--dim", o->dim, "Observation dimension");
  demo->add_option("--sequences", o->sequences, "Number of sequences");
  demo->add_option("--length", o->length, "Frames per sequence");
  add_threads_option(demo, o->threads);
  demo->add_option("--seed", o->seed, "Random seed");
  demo->callback(on_root([o, &output] { run_demo(*o, output); }));
}

}  // namespace avmap::apps
