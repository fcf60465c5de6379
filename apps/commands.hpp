// Subcommand registration for the avmap command line.
#pragma once

#include <CLI/CLI.hpp>

namespace avmap::apps {

// How a command reports progress.
struct Output {
  bool quiet = false;
  bool json = false;
};

void add_hmm_commands(CLI::App& app, const Output& output);
void add_demo_command(CLI::App& app, const Output& output);
void add_synthetic_command(CLI::App& app, const Output& output);
void add_features_command(CLI::App& app, const Output& output);
void add_av_commands(CLI::App& app, const Output& output);
void add_sweep_command(CLI::App& app, const Output& output);
void add_corpus_command(CLI::App& app, const Output& output);

}  // namespace avmap::apps
