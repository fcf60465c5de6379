// avmap: the command line. Library logic lives in kernels/, hmm/, features/, io/ and pipeline/.
#include "commands.hpp"

#include "avmap/kernels/error.hpp"

#include <cstdio>
#include <exception>

int main(int argc, char** argv) {
  CLI::App app{"avmap: audio-to-visual mapping with cross-modal hidden Markov models"};
  app.require_subcommand(1);
  // Global flags are accepted before or after the subcommand, and every
  // option's default shows in --help.
  app.fallthrough();
  app.option_defaults()->always_capture_default();
  avmap::apps::Output output;
  app.add_flag("-q,--quiet", output.quiet, "Print only results, no progress");
  app.add_flag("--json", output.json, "Print machine-readable JSON lines");
  avmap::apps::add_hmm_commands(app, output);
  avmap::apps::add_demo_command(app, output);
  avmap::apps::add_synthetic_command(app, output);
  avmap::apps::add_features_command(app, output);
  avmap::apps::add_av_commands(app, output);
  avmap::apps::add_sweep_command(app, output);
  avmap::apps::add_corpus_command(app, output);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const avmap::Error& e) {
    std::fprintf(stderr, "avmap: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "avmap: internal error: %s\n", e.what());
    return 2;
  }
  return 0;
}
