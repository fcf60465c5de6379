// Subcommand registration for the avmap command line.
#pragma once

#include "avmap/hmm/threads.hpp"
#include "avmap/pipeline/distributed.hpp"

#include <CLI/CLI.hpp>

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

}  // namespace avmap::apps
