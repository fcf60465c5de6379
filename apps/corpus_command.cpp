// avmap corpus scan | manifest: check every utterance of a corpus at once, and
// write manifests from folders so that nobody hand-writes JSON.
#include "commands.hpp"
#include "corpus_options.hpp"
#include "output.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/corpus_check.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <map>
#include <memory>

namespace avmap::apps {
namespace {

using nlohmann::json;

struct ScanOptions {
  CorpusOptions corpus;
  FrontEndOptions front_end;
};

void run_scan(const ScanOptions& o, const Output& output) {
  const char* who = "corpus scan";
  const pipeline::FrontEnd front_end = o.front_end.resolve(who);
  const pipeline::Corpus corpus = o.corpus.corpus();
  const auto utterances = o.corpus.select(corpus, who);
  const auto checks = pipeline::check_utterances(corpus, utterances, front_end, o.corpus.policy.length_tolerance, o.corpus.threads);
  std::size_t unusable = 0, warnings = 0;
  std::map<std::string, std::size_t> usable_per_split;
  for (const auto& c : checks) {
    if (c.usable()) ++usable_per_split[c.split];
    else ++unusable;
    for (const auto& p : c.problems) warnings += !p.fatal;
  }
  if (output.json) {
    json problems = json::array();
    for (const auto& c : checks)
      for (const auto& p : c.problems)
        problems.push_back({{"utterance", c.id}, {"speaker", c.speaker}, {"split", c.split}, {"severity", p.fatal ? "error" : "warning"},
                            {"message", p.message}});
    json per_split = json::object();
    for (const auto& [split, n] : usable_per_split) per_split[split] = n;
    print_json({{"corpus", corpus.name}, {"motion_format", corpus.motion_format}, {"utterances", checks.size()},
                {"usable", checks.size() - unusable}, {"unusable", unusable}, {"warnings", warnings}, {"usable_per_split", per_split},
                {"length_tolerance", o.corpus.policy.length_tolerance}, {"problems", problems}, {"notes", corpus.notes}});
  } else {
    const auto chosen = speakers_in(utterances);
    print_line(fmt::format("corpus scan: {} ({}), {}, {} {}; length tolerance {:.3f} s", corpus.name, corpus.motion_format,
                           count_of(checks.size(), "utterance"), chosen.size() == 1 ? "speaker" : "speakers", fmt::join(chosen, ", "),
                           o.corpus.policy.length_tolerance));
    std::size_t width = 9;
    for (const auto& c : checks) width = std::max(width, c.id.size());
    bool header = false;
    for (const auto& c : checks)
      for (const auto& p : c.problems) {
        if (!header) print_line(fmt::format("{:<{}}  {:<10}  {:<8}  problem", "utterance", width, "split", "severity")), header = true;
        print_line(fmt::format("{:<{}}  {:<10}  {:<8}  {}", c.id, width, c.split, p.fatal ? "error" : "warning", p.message));
      }
    for (const auto& note : corpus.notes) print_line(fmt::format("note: {}", note));
    std::string splits;
    for (const auto& [split, n] : usable_per_split) splits += fmt::format("{}{} {}", splits.empty() ? "" : ", ", split, n);
    print_line(fmt::format("corpus scan: {} usable ({}), {} unusable, {} warnings", checks.size() - unusable,
                           splits.empty() ? "none" : splits, unusable, warnings));
  }
  if (unusable > 0)
    fail("corpus scan: {} of {} unusable (train, eval, synth and sweep skip them; --strict makes them errors)", unusable,
         count_of(checks.size(), "utterance"));
}

struct ManifestOptions {
  CorpusOptions corpus;  // --stem-e2va (with --speaker)
  pipeline::FolderManifestOptions folder;
  std::string folder_path, out;
  std::vector<std::string> channels, articulators, split_rules;
};

// "NAME=PLUS-MINUS", split at the '-' that leaves two channels of the layout.
pipeline::VisualLayout::Articulator parse_articulator(const std::string& text, const std::vector<std::string>& channels) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0) fail("corpus manifest: --articulator '{}': expected NAME=PLUS-MINUS (e.g. MH=UL_y-LL_y)", text);
  const std::string name = text.substr(0, eq), rest = text.substr(eq + 1);
  auto known = [&](const std::string& c) { return std::find(channels.begin(), channels.end(), c) != channels.end(); };
  for (std::size_t at = rest.find('-'); at != std::string::npos; at = rest.find('-', at + 1))
    if (known(rest.substr(0, at)) && known(rest.substr(at + 1))) return {name, rest.substr(0, at), rest.substr(at + 1)};
  fail("corpus manifest: --articulator '{}': '{}' is not two --channels joined by '-' (channels: {})", text, rest, fmt::join(channels, ", "));
}

void run_manifest(ManifestOptions o, const Output& output) {
  const char* who = "corpus manifest";
  pipeline::Corpus corpus;
  if (!o.folder_path.empty()) {
    if (o.corpus.given()) fail("corpus manifest: give --folder DIR or --stem-e2va DIR, not both");
    if (o.folder.motion_format.empty())
      fail("corpus manifest: --folder needs --motion-format ({})", fmt::join(pipeline::motion_formats(), ", "));
    o.folder.folder = o.folder_path;
    if (!o.channels.empty()) {
      pipeline::VisualLayout layout;
      layout.channels = o.channels;
      for (const auto& a : o.articulators) layout.articulators.push_back(parse_articulator(a, o.channels));
      o.folder.layout = layout;
    } else if (!o.articulators.empty()) {
      fail("corpus manifest: --articulator needs --channels (the visual vector it is measured in)");
    }
    for (const auto& rule : o.split_rules) {
      const auto eq = rule.find('=');
      if (eq == std::string::npos || eq == 0) fail("corpus manifest: --split-rule '{}': expected SPLIT=REGEX (e.g. test=.*_0[0-9])", rule);
      o.folder.split_rules.emplace_back(rule.substr(0, eq), rule.substr(eq + 1));
    }
    corpus = pipeline::folder_corpus(o.folder);
  } else {
    if (o.corpus.stem.empty()) fail("corpus manifest: give --stem-e2va DIR or --folder DIR (with --motion-format)");
    corpus = o.corpus.corpus();
    corpus.utterances = o.corpus.select(corpus, who, "");
  }
  pipeline::save_manifest(o.out, corpus);
  std::map<std::string, std::size_t> per_split;
  for (const auto& u : corpus.utterances) ++per_split[u.split];
  if (output.json) {
    print_json({{"manifest", o.out}, {"utterances", corpus.utterances.size()}, {"per_split", per_split},
                {"speakers", corpus.speakers()}, {"notes", corpus.notes}});
    return;
  }
  for (const auto& note : corpus.notes) print_line(fmt::format("note: {}", note));
  std::string splits;
  for (const auto& [split, n] : per_split) splits += fmt::format("{}{} {}", splits.empty() ? "" : ", ", split, n);
  if (!output.quiet)
    print_line(fmt::format("corpus manifest: {} ({}) of {}, {} {}; wrote {}", count_of(corpus.utterances.size(), "utterance"), splits,
                           corpus.name, corpus.speakers().size() == 1 ? "speaker" : "speakers", fmt::join(corpus.speakers(), ", "), o.out));
}

}  // namespace

void add_corpus_command(CLI::App& app, const Output& output) {
  CLI::App* corpus = app.add_subcommand("corpus", "Check a corpus, or write its manifest");
  corpus->require_subcommand(1);

  auto s = std::make_shared<ScanOptions>();
  CLI::App* scan = corpus->add_subcommand("scan", "Check every utterance and print every problem at once (non-zero exit if any is unusable)");
  add_corpus_options(scan, s->corpus, {"", true, true, true, false});
  scan->add_option("--split", s->corpus.split, "Only this split (default: all)");
  add_front_end_options(scan, s->front_end);
  scan->callback(on_root([s, &output] { run_scan(*s, output); }));

  auto m = std::make_shared<ManifestOptions>();
  CLI::App* manifest = corpus->add_subcommand("manifest", "Write a manifest from a STEM-E2VA folder or a folder of audio + motion pairs");
  manifest->add_option("--stem-e2va", m->corpus.stem, "STEM-E2VA folder (wavfiles/, matfiles/)");
  manifest->add_option("--speaker", m->corpus.speakers, "With --stem-e2va: only these speakers")->delimiter(',');
  manifest->add_option("--folder", m->folder_path, "Folder of audio + motion files, paired by file stem (searched recursively)");
  manifest->add_option("--motion-format", m->folder.motion_format, "With --folder: stem-e2va | mview | mocha | xrmb | csv");
  manifest->add_option("--motion-rate", m->folder.motion_rate, "With csv motion: its frame rate (Hz)");
  manifest->add_option("--channels", m->channels, "Visual vector channels (required for csv; default: the format's layout)")->delimiter(',');
  manifest->add_option("--articulator", m->articulators, "Articulator NAME=PLUS-MINUS over --channels (e.g. MH=UL_y-LL_y); repeatable");
  manifest->add_option("--name", m->folder.name, "Corpus name (default: the folder's name)");
  manifest->add_option("--speaker-name", m->folder.speaker, "Speaker of every utterance (default: the corpus name)");
  manifest->add_option("--speaker-pattern", m->folder.speaker_pattern, "Regex whose first group, searched in the id, is the speaker");
  manifest->add_option("--split-rule", m->split_rules, "SPLIT=REGEX on the id (full match; first rule wins); repeatable");
  manifest->add_option("--default-split", m->folder.default_split, "Split of ids no rule matches");
  manifest->add_option("-o,--output", m->out, "Manifest to write (JSON)")->required();
  manifest->callback(on_root([m, &output] { run_manifest(*m, output); }));
}

}  // namespace avmap::apps
