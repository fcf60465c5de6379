// avmap: the command line. Library logic lives in kernels/, hmm/, features/, io/ and pipeline/.
#include "commands.hpp"

#include "output.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/distributed.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <sstream>
#include <string>
#include <vector>

#ifndef AVMAP_VERSION
#define AVMAP_VERSION "unknown"
#endif

namespace {

// The subcommand chain CLI11 had reached ("avmap train", "avmap hmm fit").
CLI::App* deepest_command(CLI::App& app, std::string& name) {
  CLI::App* at = &app;
  name = "avmap";
  for (;;) {
    const auto parsed = at->get_subcommands();
    if (parsed.empty()) return at;
    at = parsed.front();
    name += " " + at->get_name();
  }
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// The option names of `command` and of the main program (global flags).
std::vector<std::string> option_names(const CLI::App* command, const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::App* c : {command, &app})
    for (const CLI::Option* o : c->get_options()) {
      for (const auto& l : o->get_lnames()) names.push_back("--" + l);
      for (const auto& s : o->get_snames()) names.push_back("-" + s);
    }
  return names;
}

// "unknown option --sttes (did you mean --states?)" for each unexpected
// option; the values that followed them are not listed.
std::string unexpected_arguments(const std::string& message, const CLI::App* command, const CLI::App& app) {
  const auto colon = message.find(": ");
  std::vector<std::string> words;
  std::istringstream in(colon == std::string::npos ? std::string() : message.substr(colon + 2));
  for (std::string w; in >> w;) words.push_back(w);
  std::reverse(words.begin(), words.end());  // CLI11 lists them last first
  const auto names = option_names(command, app);
  std::vector<std::string> parts;
  for (const auto& w : words) {
    if (w.size() < 2 || w[0] != '-') continue;
    const std::string name = w.substr(0, w.find('='));
    std::string best;
    std::size_t best_distance = 3;
    for (const auto& n : names) {
      const std::size_t d = edit_distance(name, n);
      const bool prefix = n.size() > name.size() && name.size() >= 4 && n.compare(0, name.size(), name) == 0;
      if (d < best_distance || (prefix && best.empty())) best = n, best_distance = prefix ? std::min(d, best_distance) : d;
    }
    parts.push_back(best.empty() ? fmt::format("unknown option {}", name) : fmt::format("unknown option {} (did you mean {}?)", name, best));
  }
  if (parts.empty()) {
    std::vector<std::string> values;
    for (const auto& w : words) values.push_back("'" + w + "'");
    return fmt::format("unexpected argument{} {}", values.size() == 1 ? "" : "s", fmt::join(values, " "));
  }
  return fmt::format("{}", fmt::join(parts, "; "));
}

// The first word that is not a global flag must be a command; CLI11 alone
// would print the main help (exit 0) for `avmap adjust --help`.
std::string unknown_command(int argc, char** argv, const CLI::App& app) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-q" || a == "--quiet" || a == "--json") continue;
    if (!a.empty() && a[0] == '-') return {};
    for (const CLI::App* c : app.get_subcommands([](const CLI::App*) { return true; }))
      if (c->check_name(a)) return {};
    return a;
  }
  return {};
}

std::vector<std::string> command_names(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::App* c : app.get_subcommands([](const CLI::App*) { return true; })) names.push_back(c->get_name());
  return names;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"avmap: audio-to-visual mapping with cross-modal hidden Markov models"};
  app.require_subcommand(1);
  // Global flags are accepted before or after the subcommand, and every
  // option's default shows in --help.
  app.fallthrough();
  app.option_defaults()->always_capture_default();
  app.set_version_flag("--version", "avmap " AVMAP_VERSION);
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
  avmap::apps::add_adapt_command(app, output);
  using avmap::pipeline::Processes;
  // Under mpirun: every rank parses and runs the command; rank 0 alone prints
  // (the others' standard output goes nowhere) and writes; an error on any
  // rank ends them all, with that rank's message.
  auto failed = [&](const std::string& text, int status) {
    // One line, whatever the input put into the message (a newline in an option's value, say).
    std::string message;
    for (const char c : text) message += c == '\n' ? std::string("\\n") : c == '\r' ? std::string("\\r") : std::string(1, c);
    Processes& p = Processes::world();
    if (p.distributed()) std::fprintf(stderr, "avmap: rank %d of %d: %s\n", p.rank(), p.size(), message.c_str());
    else std::fprintf(stderr, "avmap: %s\n", message.c_str());
    std::fflush(stderr);
    if (p.distributed()) p.abort(status);
    return status;
  };
  try {
    Processes::start(argc, argv);
    Processes& processes = Processes::world();
    if (processes.distributed()) {
      // The same command and options on every rank, before any work (`mpirun … : …` with two commands would deadlock).
      std::string command;
      for (int i = 1; i < argc; ++i) command += (i > 1 ? " " : "") + std::string(argv[i]);
      processes.agree("the command line", std::hash<std::string>{}(command), "avmap " + command);
    }
    if (!processes.root()) {
      if (!std::freopen("/dev/null", "w", stdout)) return failed("cannot silence standard output", 2);
      avmap::apps::warnings_printed() = false;
    }
    if (const std::string unknown = unknown_command(argc, argv, app); !unknown.empty())
      return failed(fmt::format("unknown command '{}' (commands: {}; avmap --help lists them)", unknown, fmt::join(command_names(app), ", ")), 2);
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // One line: the command, what is wrong, where to look.
    std::string name;
    const CLI::App* command = deepest_command(app, name);
    std::string what = e.what();
    if (dynamic_cast<const CLI::ExtrasError*>(&e)) what = unexpected_arguments(what, command, app);
    if (command == &app && dynamic_cast<const CLI::RequiredError*>(&e))
      what = fmt::format("give a command ({})", fmt::join(command_names(app), ", "));
    const std::string prefix = command == &app ? "" : name.substr(6) + ": ";
    return failed(fmt::format("{}{} (see {} --help)", prefix, what, name), 2);
  } catch (const avmap::Error& e) {
    return failed(e.what(), 1);
  } catch (const std::exception& e) {
    return failed(std::string("internal error: ") + e.what(), 2);
  }
  // Every result on standard output was written: a full disk or a closed pipe is an error, not success.
  if (std::fflush(stdout) != 0 || std::ferror(stdout))
    return failed(fmt::format("cannot write standard output: {}", std::strerror(errno ? errno : EIO)), 1);
  Processes::stop();
  return 0;
}
