// avmap sweep: a grid of audio-to-visual models, one CSV row per configuration.
#include "adaptation_options.hpp"
#include "commands.hpp"
#include "corpus_options.hpp"
#include "output.hpp"

#include "avmap/io/files.hpp"
#include "avmap/pipeline/sweep.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <set>

namespace avmap::apps {
namespace {

struct SweepCommandOptions {
  CorpusOptions corpus;
  FrontEndOptions front_end;
  std::vector<std::string> speakers, eval_speakers, methods = {"rhmm", "lms", "hmmi"}, features = {"lda"}, contexts = {"on"},
                                     covariances = {"full"}, eval_splits, normalizations = {"none"};
  std::string target_split;
  std::vector<std::string> adaptations;
  std::string adapt_split = "validation";
  AdaptationFlags adaptation;
  std::vector<int> states = {24}, mixtures = {1};
  std::vector<std::uint64_t> seeds = {0};
  std::string train_split = "train", out;
  int iterations = 100;
  double tolerance = 1e-4;
  bool list = false;
};

// Orders rows by their configuration columns, numbers by value.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const std::size_t ei = std::min(a.find(',', i), a.size()), ej = std::min(b.find(',', j), b.size());
    const std::string x = a.substr(i, ei - i), y = b.substr(j, ej - j);
    if (x != y) {
      const bool nx = !x.empty() && std::all_of(x.begin(), x.end(), ::isdigit), ny = !y.empty() && std::all_of(y.begin(), y.end(), ::isdigit);
      if (nx && ny && x.size() != y.size()) return x.size() < y.size();
      return x < y;
    }
    i = ei + 1;
    j = ej + 1;
  }
  return a.size() < b.size();
}

std::string duration(double seconds) {
  const long s = long(seconds + 0.5);
  return s >= 3600 ? fmt::format("{}h{:02}m", s / 3600, s / 60 % 60) : s >= 60 ? fmt::format("{}m{:02}s", s / 60, s % 60) : fmt::format("{}s", s);
}

void run_sweep_command(const SweepCommandOptions& o, const Output& output) {
  const char* who = "sweep";
  io::refuse_output_over_input(who, o.out, o.corpus.manifest, "manifest");
  const pipeline::FrontEnd front_end = o.front_end.resolve(who);
  pipeline::Corpus corpus = o.corpus.corpus();
  if (!o.corpus.utterances.empty()) {  // only these utterances, whatever their split
    for (const auto& id : o.corpus.utterances)
      if (std::none_of(corpus.utterances.begin(), corpus.utterances.end(), [&](const auto& u) { return u.id == id; }))
        fail("sweep: no utterance '{}' in {}", id, corpus.name);
    std::erase_if(corpus.utterances, [&](const auto& u) {
      return std::find(o.corpus.utterances.begin(), o.corpus.utterances.end(), u.id) == o.corpus.utterances.end();
    });
  }
  // Scored on --eval-split (or --split), else on the corpus's validation and test splits, whichever it has.
  std::vector<std::string> eval_splits = o.eval_splits;
  if (eval_splits.empty()) {
    for (const char* s : {"validation", "test"})
      if (const auto all = corpus.splits(); std::find(all.begin(), all.end(), s) != all.end()) eval_splits.push_back(s);
    if (eval_splits.empty())
      fail("sweep: {} has no validation or test split (splits: {}); name the splits to score with --eval-split", corpus.name,
           fmt::join(corpus.splits(), ", "));
  }
  pipeline::SweepGrid grid;
  grid.speakers = o.speakers;
  if (grid.speakers.empty()) grid.speakers = corpus.speakers();  // every speaker of the corpus, separately
  grid.eval_speakers = o.eval_speakers;
  grid.normalizations.clear();
  for (const auto& n : o.normalizations) grid.normalizations.push_back(pipeline::parse_normalization(n, who));
  grid.target_split = o.target_split;
  grid.adaptations = o.adaptations;
  if (o.adaptation.method != "cmllr") fail("sweep: the adaptation methods are an axis: give them with --adaptation, not --adapt-method");
  const auto known = corpus.speakers();
  std::vector<std::string> selections = o.eval_speakers;
  for (const auto& field : grid.speakers) {
    const pipeline::SpeakerField f = pipeline::parse_speaker_field(field, who);
    selections.push_back(f.train);
    selections.push_back(f.eval);
  }
  for (const auto& selection : selections)
    for (const auto& s : pipeline::speakers_of(selection))
      if (std::find(known.begin(), known.end(), s) == known.end())
        fail("sweep: no speaker '{}' in {} (speakers: {}; A+B pools speakers, all pools every one)", s, corpus.name, fmt::join(known, ", "));
  const auto splits = corpus.splits();
  std::vector<std::string> used_splits = eval_splits;
  used_splits.push_back(o.train_split);
  if (!o.target_split.empty()) used_splits.push_back(o.target_split);
  if (!o.adaptations.empty()) used_splits.push_back(o.adapt_split);
  for (const std::string& split : used_splits)
    if (std::find(splits.begin(), splits.end(), split) == splits.end())
      fail("sweep: no split '{}' in {} (splits: {})", split, corpus.name, fmt::join(splits, ", "));
  for (const auto& m : o.methods) grid.methods.push_back(hmm::parse_mapping_method(m, who));
  grid.features = o.features;
  for (const auto& c : o.contexts) grid.contexts.push_back(parse_switch(c, who));
  grid.states = o.states;
  grid.mixtures = o.mixtures;
  for (const auto& c : o.covariances) grid.covariances.push_back(pipeline::parse_covariance_spec(c, "sweep"));
  grid.seeds = o.seeds;
  const std::vector<pipeline::SweepConfig> configs = grid.expand();

  const std::string header = pipeline::sweep_header(eval_splits, pipeline::sweep_articulators(corpus));
  bool upgraded = false;
  std::map<std::string, std::string> rows = pipeline::read_sweep_file(o.out, header, &upgraded);
  if (upgraded && !output.quiet)
    warn(who, fmt::format("{} is an older sweep file: its {} rows get an empty error column (and empty decreases, "
                          "hmmi_cap_hits and hmmi_decreases where it has none; not recorded then); the file is rewritten "
                          "with those columns when a row is added",
                          o.out, rows.size()));
  std::set<std::string> done;
  std::size_t to_run = 0;
  std::size_t retried = 0;
  for (const auto& c : configs) {
    const auto row = rows.find(c.key());
    if (row != rows.end() && !pipeline::sweep_row_failed(row->second)) done.insert(c.key());
    else ++to_run, retried += row != rows.end();
  }
  if (!output.json && !output.quiet)
    print_line(fmt::format("sweep: {}, {} already in {}, {} to run{}{}", count_of(configs.size(), "configuration"), done.size(), o.out, to_run,
                           retried ? fmt::format(" ({} failed before, retried)", retried) : "", ranks_note(pipeline::Processes::world())));
  if (o.list) {
    std::string text = std::string(pipeline::kSweepConfigColumns) + "\n";
    for (const auto& c : configs)
      if (!done.count(c.key())) text += c.key() + "\n";
    write_stdout(text);
    return;
  }
  if (to_run == 0) return;

  pipeline::SweepOptions options;
  options.train_split = o.train_split;
  options.eval_splits = eval_splits;
  options.adaptation = o.adaptation.resolve(who);
  options.adapt_split = o.adapt_split;
  options.data = o.corpus.dataset(front_end, output, who);
  // Under mpirun: features loaded in shares, configurations handed out to every rank, rank 0 writes the rows.
  options.data.processes = &pipeline::Processes::world();
  options.threads = o.corpus.threads;
  options.model.mapper.training.max_iterations = o.iterations;
  options.model.mapper.training.tolerance = o.tolerance;

  auto write = [&] {
    std::vector<const std::string*> lines;
    for (const auto& [key, line] : rows) lines.push_back(&line);
    std::sort(lines.begin(), lines.end(), [](auto* a, auto* b) { return natural_less(*a, *b); });
    std::string text = header + "\n";
    for (const auto* line : lines) text += *line + "\n";
    io::write_file_atomically(o.out, text);
  };
  const auto start = std::chrono::steady_clock::now();
  auto training_start = start;  // after the last split is loaded
  auto since = [](auto t) { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count(); };
  std::size_t finished = 0, failed = 0;
  pipeline::SweepCallbacks callbacks;
  callbacks.on_loaded = [&](const std::string& speaker, const std::string& split, const pipeline::Dataset& d) {
    report_dataset(d, fmt::format("sweep: {} {}", speaker, split));
    training_start = std::chrono::steady_clock::now();
  };
  // ETA from the cost model (training_cost) calibrated on what has finished:
  // training time so far × cost left / cost done.
  auto eta_seconds = [&](const pipeline::SweepProgress& p) {
    return p.cost_done > 0.0 ? since(training_start) * (p.cost_total - p.cost_done) / p.cost_done : 0.0;
  };
  callbacks.on_row = [&](const pipeline::SweepRow& r, const pipeline::SweepProgress& p) {
    const std::string line = pipeline::format_sweep_row(r);
    rows[r.config.key()] = line;
    write();  // after every row: a stopped sweep keeps what it finished
    ++finished;
    const double elapsed = since(start);
    if (output.json) {
      print_json({{"done", finished + failed}, {"total", to_run}, {"row", line}, {"elapsed", elapsed}, {"eta", eta_seconds(p)}});
    } else if (!output.quiet) {
      std::string scores;
      for (std::size_t s = 0; s < r.splits.size(); ++s) scores += fmt::format(" {} {:.3f}", eval_splits[s], r.splits[s].mean_cc());
      const std::size_t n = finished + failed;
      print_line(fmt::format("[{:>{}}/{}] {}: CC{} ({} its, {:.1f} s)  elapsed {}, ETA {}", n, std::to_string(to_run).size(), to_run,
                             r.config.label(), scores, r.iterations, r.train_seconds, duration(elapsed), duration(eta_seconds(p))));
    }
  };
  callbacks.on_error = [&](const pipeline::SweepConfig& c, const std::string& error, const pipeline::SweepProgress&) {
    ++failed;
    rows[c.key()] = pipeline::format_failed_sweep_row(c, error, header);
    write();
    warn(who, fmt::format("{} failed: {}", c.label(), error));
  };
  pipeline::run_sweep(corpus, configs, done, options, callbacks);
  if (!output.json && !output.quiet)
    std::printf("sweep: %zu configurations finished, %zu failed; wrote %s\n", finished, failed, o.out.c_str());
  if (failed > 0) fail("sweep: {} failed (their rows in {} say why; running the sweep again retries them)", count_of(failed, "configuration"), o.out);
}

}  // namespace

void add_sweep_command(CLI::App& app, const Output& output) {
  auto o = std::make_shared<SweepCommandOptions>();
  CLI::App* c = app.add_subcommand("sweep", "Train and score a grid of models (parallel, resumable; one CSV row each)");
  add_corpus_options(c, o->corpus, {"", false, false, true, true});
  c->add_option("--speaker", o->speakers, "Speakers, each a grid value (default: every speaker separately; A+B: pooled; all: every one pooled)")->delimiter(',');
  c->add_option("--eval-speaker", o->eval_speakers,
                "Evaluate each training selection on each of these instead of itself (cross-speaker; A+B pooled)")
      ->delimiter(',');
  c->add_option("--normalize", o->normalizations, "none,speaker,utterance (speaker normalisation, SPEC 1.6)")
      ->delimiter(',')
      ->capture_default_str();
  c->add_option("--target-split", o->target_split,
                "Normalised configurations: each evaluated speaker's statistics from its utterances of this split (default: the "
                "model's own of a training speaker, else unknown)");
  c->add_option("--adaptation", o->adaptations,
                "An axis: each configuration adapted to its evaluated speaker by each of these (none, cmllr, vtln+cmllr, mllr, …; "
                "see adapt) on its audio of --adapt-split, before scoring")
      ->delimiter(',');
  c->add_option("--adapt-split", o->adapt_split, "The split of the evaluated speaker's audio the adaptations are estimated on")
      ->capture_default_str();
  add_adaptation_options(c, o->adaptation);
  c->add_option("--method", o->methods, "any of rhmm,lms,hmmi,lms-mlpg,hmmi-mlpg")->delimiter(',')->capture_default_str();
  c->add_option("--features", o->features, "pp,lpc,lsf,mfcc,pcbf,comb,lda")->delimiter(',')->capture_default_str();
  c->add_option("--context", o->contexts, "on,off")->delimiter(',')->capture_default_str();
  c->add_option("--states,-N", o->states, "State counts")->delimiter(',')->capture_default_str();
  c->add_option("--mixtures,-M", o->mixtures, "Gaussians per state")->delimiter(',')->capture_default_str();
  c->add_option("--cov", o->covariances, "full,diag, each with its regularisation: full+eigen:0.01, full+shrink:0.001:100, …")
      ->delimiter(',')
      ->capture_default_str();
  c->add_option("--seed", o->seeds, "k-means++ seeds")->delimiter(',')->capture_default_str();
  c->add_option("--iterations", o->iterations, "Baum-Welch iteration cap")->capture_default_str();
  c->add_option("--tol", o->tolerance, "Relative log-likelihood change that counts as converged")->capture_default_str();
  c->add_option("--train-split", o->train_split, "Split the models are trained on")->capture_default_str();
  c->add_option("--eval-split,--split", o->eval_splits, "Splits they are scored on (default: validation,test, those the corpus has)")
      ->delimiter(',');
  c->add_option("--utterance", o->corpus.utterances, "Only these utterance ids, in whatever split they are (comma-separated)")
      ->delimiter(',');
  add_front_end_options(c, o->front_end);
  c->add_flag("--list", o->list, "Print the configurations still to run and stop");
  c->add_option("-o,--output", o->out, "Sweep CSV (read first: finished configurations are skipped)")->required();
  c->callback([o, &output] { run_sweep_command(*o, output); });
}

}  // namespace avmap::apps
