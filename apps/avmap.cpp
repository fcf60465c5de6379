// avmap: the command line. Library logic lives in kernels/, hmm/, features/, io/ and pipeline/.
#include "commands.hpp"

#include "output.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/distributed.hpp"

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
  avmap::apps::add_render_command(app, output);
  avmap::apps::add_stream_command(app, output);
  using avmap::pipeline::Processes;
  // Under mpirun: every rank parses and runs the command; rank 0 alone prints
  // (the others' standard output goes nowhere) and writes; an error on any
  // rank ends them all, with that rank's message.
  auto failed = [&](const std::string& message, int status) {
    Processes& p = Processes::world();
    if (p.distributed()) std::fprintf(stderr, "avmap: rank %d of %d: %s\n", p.rank(), p.size(), message.c_str());
    else std::fprintf(stderr, "avmap: %s\n", message.c_str());
    std::fflush(stderr);
    if (p.distributed()) p.abort(status);
    return status;
  };
  try {
    Processes::start(argc, argv);
    if (!Processes::world().root()) {
      if (!std::freopen("/dev/null", "w", stdout)) return failed("cannot silence standard output", 2);
      avmap::apps::warnings_printed() = false;
    }
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int status = app.exit(e);
    if (Processes::world().distributed() && status != 0) Processes::world().abort(status);
    Processes::stop();
    return status;
  } catch (const avmap::Error& e) {
    return failed(e.what(), 1);
  } catch (const std::exception& e) {
    return failed(std::string("internal error: ") + e.what(), 2);
  }
  Processes::stop();
  return 0;
}
