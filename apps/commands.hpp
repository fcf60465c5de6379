// Subcommand registration for the avmap command line.
#pragma once

#include "avmap/pipeline/distributed.hpp"

#include <CLI/CLI.hpp>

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

void add_hmm_commands(CLI::App& app, const Output& output);
void add_demo_command(CLI::App& app, const Output& output);
void add_synthetic_command(CLI::App& app, const Output& output);
void add_features_command(CLI::App& app, const Output& output);
void add_av_commands(CLI::App& app, const Output& output);
void add_sweep_command(CLI::App& app, const Output& output);
void add_corpus_command(CLI::App& app, const Output& output);
void add_render_command(CLI::App& app, const Output& output);
void add_stream_command(CLI::App& app, const Output& output);

}  // namespace avmap::apps
