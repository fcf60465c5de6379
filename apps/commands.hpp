// Subcommand registration for the avmap command line.
#pragma once

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/threads.hpp"
#include "avmap/pipeline/distributed.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <stdexcept>
#include <string>

namespace avmap::apps {

// How a command reports progress.
struct Output {
  bool quiet = false;
  bool json = false;
};

// A command that does not run distributed (all but hmm fit, train and sweep):
// under mpirun, rank 0 does it and the others do nothing.
template <class F>
auto on_root(F body) {
  return [body] {
    if (pipeline::Processes::world().root()) body();
  };
}

// --threads N (0: all cores), bounded by hmm::max_worker_threads().
inline CLI::Option* add_threads_option(CLI::App* command, int& threads) {
  return command->add_option("--threads", threads, "Worker threads (0: all cores)")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            long long n = 0;
            try {
              std::size_t used = 0;
              n = std::stoll(text, &used);
              if (used != text.size()) throw std::invalid_argument(text);
            } catch (const std::exception&) {
              return "expected a whole number of threads, got '" + text + "'";
            }
            if (n < 0 || n > hmm::max_worker_threads())
              return "takes 0 (all cores) to " + std::to_string(hmm::max_worker_threads()) + " (" +
                     std::to_string(hmm::kMaxThreadsPerCore) + " per hardware thread of this machine), got " + text;
            return {};
          },
          "THREADS"));
}

void add_hmm_commands(CLI::App& app, const Output& output);
void add_demo_command(CLI::App& app, const Output& output);
void add_synthetic_command(CLI::App& app, const Output& output);
void add_features_command(CLI::App& app, const Output& output);
void add_av_commands(CLI::App& app, const Output& output);
void add_sweep_command(CLI::App& app, const Output& output);
void add_corpus_command(CLI::App& app, const Output& output);
void add_render_command(CLI::App& app, const Output& output);
void add_stream_command(CLI::App& app, const Output& output);
void add_adapt_command(CLI::App& app, const Output& output);

// --bounded-densities and --bound-margin (hmm fit, train): into the Baum-Welch options.
inline void add_bounded_density_options(CLI::App* command, hmm::TrainingOptions& options) {
  command->add_flag("--bounded-densities", options.bounded_densities,
                    "Compute a density exactly only where a bound from the previous iteration cannot put it --bound-margin nats below "
                    "its frame's best; each iteration reports the pairs computed and an upper bound on the log-likelihood "
                    "(results/engine/bounded.md)");
  command->add_option("--bound-margin", options.bound_margin, "Nats below a frame's best beyond which bounded densities skip a pair (40)")
      ->check(CLI::PositiveNumber);
}

// An iteration line's bounded-density part ("" unless it had bounded densities), and its JSON fields.
inline void add_bounded_json(nlohmann::json& j, const hmm::IterationRecord& r) {
  if (!r.bounded) return;
  j["exact_fraction"] = r.exact_fraction;
  j["log_likelihood_bound"] = r.log_likelihood_bound;
}
inline std::string bounded_note(const hmm::IterationRecord& r) {
  if (!r.bounded) return {};
  return fmt::format("  densities {:.1f}% of pairs, loglik ≤ {:.10e}", 100.0 * r.exact_fraction, r.log_likelihood_bound);
}

}  // namespace avmap::apps
