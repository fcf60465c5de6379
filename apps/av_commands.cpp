// avmap train | synth | eval: the audio-to-visual mappers on real corpora.
#include "adaptation_options.hpp"
#include "commands.hpp"
#include "corpus_options.hpp"
#include "output.hpp"
#include "regularization_options.hpp"
#include "target_options.hpp"
#include "trajectory_csv.hpp"

#include "avmap/io/csv.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/av_model_file.hpp"
#include "avmap/pipeline/stream.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <set>

namespace avmap::apps {
namespace {

using nlohmann::json;

struct TrainOptions {
  CorpusOptions corpus;
  FrontEndOptions front_end;
  pipeline::AvModelOptions model;
  std::string method = "hmmi", covariance = "full", context = "on", normalize = "none", precision = "double", out;
  int iterations = 100;
  double tolerance = 1e-4;
  long long block_frames = hmm::kStatisticsBlockFrames;
  RegularizationOptions regularization;
  hmm::TrainingOptions bounded;  // --bounded-densities, --bound-margin
  std::string sat_form = "diagonal";
  bool vtln = false;
  std::vector<double> vtln_warps = {0.80, 1.20, 0.02};
};

void run_train(const TrainOptions& o, const Output& output) {
  const char* who = "train";
  io::refuse_output_over_input(who, o.out, o.corpus.manifest, "manifest");
  if (o.model.mapper.states < 1) fail("train: --states must be at least 1, got {}", o.model.mapper.states);
  if (o.model.mapper.mixtures < 1) fail("train: --mixtures must be at least 1, got {}", o.model.mapper.mixtures);
  pipeline::AvModelOptions m = o.model;
  pipeline::check_feature_set_name(m.features, who);
  m.context = parse_switch(o.context, who);
  m.mapper.method = hmm::parse_mapping_method(o.method, who);
  m.normalization = pipeline::parse_normalization(o.normalize, who);
  m.sat.form = hmm::parse_transform_form(o.sat_form, "train --sat-form");
  pipeline::validate(m.sat, who);
  m.mapper.covariance = hmm::parse_covariance_type(o.covariance, who);
  m.mapper.training.max_iterations = o.iterations;
  m.mapper.training.tolerance = o.tolerance;
  m.mapper.training.threads = o.corpus.threads;
  hmm::parse_training_precision(o.precision, who, m.mapper.training);
  m.mapper.training.bounded_densities = o.bounded.bounded_densities;
  m.mapper.training.bound_margin = o.bounded.bound_margin;
  m.mapper.training.block_frames = Eigen::Index(o.block_frames);
  m.mapper.training.regularization = m.mapper.initialization.regularization = o.regularization.resolve(who);
  // Under mpirun: the features of each rank's share of the utterances, then Baum-Welch over shared blocks.
  pipeline::Processes& processes = pipeline::Processes::world();
  m.mapper.training.exchange = processes.exchange();
  const pipeline::FrontEnd front_end = o.front_end.resolve(who);
  const pipeline::Corpus corpus = o.corpus.corpus();
  const auto utterances = o.corpus.select(corpus, who);
  pipeline::DatasetOptions data = o.corpus.dataset(front_end, output, who);
  data.processes = &processes;
  const auto chosen = speakers_in(utterances);
  pipeline::check_sat(m.sat, chosen);  // before any audio is read
  if (o.vtln) {
    if (chosen.size() < 2)
      fail("train --vtln: warping the training speakers pools several; the selection has {} ({})", chosen.size(), fmt::join(chosen, ", "));
    if (o.vtln_warps.size() != 3) fail("train --vtln-warps: give LOW,HIGH,STEP (three numbers), got {}", o.vtln_warps.size());
    features::warp_grid(o.vtln_warps[0], o.vtln_warps[1], o.vtln_warps[2], "train --vtln-warps");
  }
  const std::string speakers = fmt::format(", {} {}", chosen.size() == 1 ? "speaker" : "speakers", fmt::join(chosen, "+"));
  if (!output.quiet && !output.json)
    print_line(fmt::format("train: {} of {} (split {}{}); features {}{}; {}, N={}, M={}, {} covariance{}", count_of(utterances.size(), "utterance"),
                           corpus.name, o.corpus.split, speakers, m.features, m.context ? " with context" : "", o.method,
                           m.mapper.states, m.mapper.mixtures, o.covariance,
                           m.normalization == pipeline::Normalization::none ? "" : fmt::format("; {} normalisation", o.normalize)));
  const pipeline::Dataset train = pipeline::load_dataset(corpus, utterances, data, who);
  report_dataset(train, who);
  hmm::TrainingReport report;
  double elapsed = 0.0;
  const auto on_iteration = [&](const hmm::IterationRecord& r) {
    if (output.json) {
      nlohmann::json j = {{"iteration", r.iteration}, {"log_likelihood", r.log_likelihood}, {"relative_change", change_json(r.iteration, r.relative_change)},
                          {"seconds", r.seconds}, {"decreased", r.decreased}, {"events", r.events}, {"density", hmm::to_string(r.density)},
                          {"precision", kernels::to_string(r.precision)}};
      add_bounded_json(j, r);
      print_json(j);
    } else if (!output.quiet) {
      elapsed += r.seconds;
      const double eta = elapsed / r.iteration * (m.mapper.training.max_iterations - r.iteration);
      print_line(fmt::format("iter {:4}/{}  loglik {:.10e}  change {}  {:8.3f} s  (at most {:.0f} s more){}", r.iteration,
                             m.mapper.training.max_iterations, r.log_likelihood, change_text(r.iteration, r.relative_change), r.seconds, eta,
                             bounded_note(r)));
      for (const auto& e : r.events) print_line(fmt::format("           note: {}", e));
    }
  };
  std::optional<pipeline::Dataset> warped;
  std::vector<pipeline::SpeakerWarp> warps;
  if (o.vtln) {
    // Each training speaker's warp to the first one's voice, then the pooled model on the warped features.
    const pipeline::VtlnTrainingOptions v{true, o.vtln_warps[0], o.vtln_warps[1], o.vtln_warps[2]};
    warps = pipeline::training_warps(corpus, utterances, train, data, m, v);
    for (const auto& w : warps)
      if (!output.quiet && !output.json)
        print_line(w.warp == 1.0 && &w == &warps.front()
                       ? fmt::format("train: VTLN: {} is the reference voice (α = 1)", w.speaker)
                       : fmt::format("train: VTLN: {} warped by α = {:g} (audio log-likelihood per frame under {}'s model {:.4f} → {:.4f})",
                                     w.speaker, w.warp, warps.front().speaker, w.log_likelihood_unwarped, w.log_likelihood_warped));
    warped = pipeline::warped_dataset(corpus, utterances, data, warps, who);
  }
  pipeline::AvModel model = pipeline::train_av_model(warped ? *warped : train, corpus, data, m, on_iteration, &report);
  model.speaker_warps = warps;
  if (processes.root()) pipeline::save_av_model(o.out, model);
  nlohmann::json sat = nlohmann::json::array();
  for (const auto& s : model.sat_speakers) {
    sat.push_back({{"speaker", s.speaker}, {"frames", s.frames},
                   {"log_likelihood_per_frame", {{"before", s.log_likelihood_before}, {"after", s.log_likelihood_after}}}});
    if (!output.json && !output.quiet)
      print_line(fmt::format("train: speaker-adaptive training, round {} of {}: {}'s CMLLR ({}) log-likelihood per frame {:.4f} → {:.4f}",
                             model.sat.rounds, model.sat.rounds, s.speaker, hmm::to_string(model.sat.form), s.log_likelihood_before,
                             s.log_likelihood_after));
  }
  if (output.json) {
    nlohmann::json j = {{"model", o.out}, {"iterations", report.iterations.size()}, {"converged", report.converged},
                        {"seconds", report.seconds}, {"ranks", processes.size()}, {"decreases", report.decreases},
                        {"utterances", train.utterances.size()}, {"skipped", skipped_json(train.skipped)}};
    if (model.sat.rounds > 0) j["sat"] = {{"rounds", model.sat.rounds}, {"form", hmm::to_string(model.sat.form)}, {"speakers", sat}};
    if (!model.speaker_warps.empty()) {
      nlohmann::json warps = nlohmann::json::array();
      for (const auto& w : model.speaker_warps) warps.push_back({{"speaker", w.speaker}, {"warp", w.warp}, {"frames", w.frames}});
      j["training_warps"] = warps;
    }
    print_json(j);
  } else
    print_line(fmt::format("train: {} after {} ({:.2f} s{}) on {} ({} skipped){}; wrote {}",
                           report.converged ? "converged" : "stopped at the cap", count_of(report.iterations.size(), "iteration"),
                           report.seconds, decreases_note(report.decreases, m.mapper.training.regularization),
                           count_of(train.utterances.size(), "utterance"), train.skipped.size(), ranks_note(processes), o.out));
}

// ---- eval ----

struct EvalOptions {
  CorpusOptions corpus;
  std::string model, out;
  bool mean_filter = false;
  int stream_lag = -1;  // ≥ 0: score what avmap stream writes with this lag
  int pitch_lookahead = -1;
  std::string target_split;     // a normalised model: each speaker's statistics from its utterances of this split
  bool unknown_target = false;  // a normalised model: use nothing the model knows of the speakers
  std::string adapt_split;      // adapt to the evaluated speaker on its audio of this split, then score
  AdaptationFlags adaptation;
};

// The three groups a model is scored on, with their dimension names.
struct ScoreGroup {
  const char* key;
  const char* title;
  std::vector<std::string> names;
  const features::Evaluation* evaluation;
};

std::vector<ScoreGroup> score_groups(const pipeline::AvModel& model, const pipeline::AvEvaluation& e) {
  std::vector<std::string> components;
  for (Eigen::Index c = 0; c < model.pca.components.cols(); ++c) components.push_back(fmt::format("pc_{}", c + 1));
  return {{"articulators", "articulators (mm)", pipeline::articulator_names(model.layout), &e.articulators},
          {"visual", "visual channels (back-projected positions, mm)", model.layout.channels, &e.positions},
          {"components", "PCA components", components, &e.components}};
}

// What eval's options allow, before anything is read (and, with the model, what it allows of them).
void check_eval_options(const EvalOptions& o) {
  if (!o.target_split.empty() && o.unknown_target) fail("eval: give --target-split or --unknown-target, not both");
  if (o.stream_lag < 0 && o.pitch_lookahead >= 0) fail("eval: --pitch-lookahead is for --stream-lag");
  if (!o.adapt_split.empty()) o.adaptation.resolve("eval");
}
void check_eval_options(const EvalOptions& o, const pipeline::AvModel& model) {
  if (model.normalization == pipeline::Normalization::none && (!o.target_split.empty() || o.unknown_target))
    fail("eval: --target-split and --unknown-target are for a speaker-normalised model (train --normalize speaker); {} is not", o.model);
}

// One evaluation: the model, its scores on the selected utterances, and (a normalised model) what was
// known of each evaluated speaker.
struct EvalRun {
  pipeline::AvModel model;
  pipeline::AvEvaluation scores;
  std::map<std::string, std::string> target_notes;  // speaker → its statistics, in words
};

EvalRun compute_eval(const EvalOptions& o, const Output& output) {
  const char* who = "eval";
  EvalRun run{pipeline::load_av_model(o.model), {}, {}};
  const pipeline::AvModel& model = run.model;
  check_eval_options(o, model);
  const pipeline::Corpus corpus = o.corpus.corpus();
  pipeline::check_compatible(model, corpus, who);
  const auto utterances = o.corpus.select(corpus, who);
  // Under mpirun: the features of each rank's share of the utterances, gathered; then each rank predicts its share.
  pipeline::Processes& processes = pipeline::Processes::world();
  pipeline::DatasetOptions data_options = o.corpus.dataset(model.front_end, output, who);
  data_options.processes = &processes;
  const pipeline::Dataset unwarped = pipeline::load_dataset(corpus, utterances, data_options, who);
  report_dataset(unwarped, who);
  // A normalised model: what is known of each evaluated speaker.
  const std::vector<std::string> evaluated = unwarped.speakers();
  std::optional<pipeline::Dataset> recordings;
  if (!o.target_split.empty()) {
    CorpusOptions own = o.corpus;
    own.utterances.clear();
    own.speakers = evaluated;
    recordings = pipeline::load_dataset(corpus, own.select(corpus, who, o.target_split),
                                        own.dataset(model.front_end, output, "eval target"), "eval --target-split");
  }
  const pipeline::TargetMap targets =
      o.unknown_target ? pipeline::TargetMap{}
                       : pipeline::evaluation_targets(model, evaluated, recordings ? &*recordings : nullptr, o.target_split + " split");
  if (model.normalization != pipeline::Normalization::none)
    for (const auto& speaker : evaluated) {
      const auto t = targets.find(speaker);
      run.target_notes[speaker] = model.describe(t == targets.end() ? pipeline::TargetStatistics{} : t->second);
    }
  if (!o.adapt_split.empty()) {
    // The evaluated speaker's audio of the adaptation split (its motion is not read), then the transform.
    if (evaluated.size() != 1)
      fail("eval: --adapt-split adapts to one speaker; the selection holds {} ({}): evaluate them one at a time", evaluated.size(),
           fmt::join(evaluated, ", "));
    CorpusOptions own = o.corpus;
    own.utterances.clear();
    own.speakers = evaluated;
    std::vector<pipeline::Recording> recordings_of_split;
    for (const auto& u : own.select(corpus, who, o.adapt_split)) recordings_of_split.push_back(pipeline::utterance_recording(corpus, u));
    pipeline::AdaptationOptions options = o.adaptation.resolve(who);
    options.threads = o.corpus.threads;
    const auto t = targets.find(evaluated.front());
    std::vector<std::string> warnings;
    run.model.adapt(
        pipeline::adapt_to_recordings(model, recordings_of_split, options, fmt::format("{} {} split", evaluated.front(), o.adapt_split),
                                      t == targets.end() ? pipeline::TargetStatistics{} : t->second, &warnings));
    for (const auto& w : warnings) warn(who, w);
  }
  // VTLN: the evaluated utterances again, read at the adapted front end's warp.
  std::optional<pipeline::Dataset> warped;
  if (model.front_end != data_options.front_end) {
    data_options.front_end = model.front_end;
    warped = pipeline::load_dataset(corpus, utterances, data_options, who);
  }
  const pipeline::Dataset& data = warped ? *warped : unwarped;
  pipeline::StreamOptions stream;
  stream.lag = o.stream_lag;
  stream.pitch_lookahead = o.pitch_lookahead;
  run.scores = o.stream_lag >= 0
                   ? pipeline::evaluate_streamed(model, corpus, data, stream, o.mean_filter, o.corpus.threads, targets, &processes)
                   : pipeline::evaluate_av_model(model, data, o.mean_filter, o.corpus.threads, {}, targets, &processes);
  return run;
}

// The CSV: one row per utterance, then pooled and the sentence mean; CC and NMSE of every dimension of every group.
std::string eval_csv(const EvalRun& run) {
  const auto groups = score_groups(run.model, run.scores);
  std::string csv = "utterance";
  for (const auto& g : groups)
    for (const auto& n : g.names) csv += fmt::format(",cc_{0},nmse_{0}", n);
  csv += "\n";
  auto row = [&](const std::string& label, auto scores_of) {
    std::string line = io::csv_field(label);
    for (const auto& g : groups) {
      const features::Scores& s = scores_of(*g.evaluation);
      for (Eigen::Index i = 0; i < Eigen::Index(g.names.size()); ++i) line += fmt::format(",{:.6f},{:.6f}", s.correlation(i), s.nmse(i));
    }
    return line + "\n";
  };
  const pipeline::AvEvaluation& e = run.scores;
  for (std::size_t i = 0; i < e.ids.size(); ++i) csv += row(e.ids[i], [&](const features::Evaluation& v) -> const features::Scores& { return v.per_sentence[i]; });
  csv += row("pooled", [](const features::Evaluation& v) -> const features::Scores& { return v.pooled; });
  csv += row("sentence_mean", [](const features::Evaluation& v) -> const features::Scores& { return v.sentence_mean; });
  return csv;
}

// --json: the pooled and sentence-mean scores of every group, and what the run was.
json eval_json(const EvalOptions& o, const EvalRun& run) {
  const pipeline::AvEvaluation& e = run.scores;
  json j = {{"model", o.model}, {"split", o.corpus.split}, {"utterances", e.ids.size()}, {"mean_filter", o.mean_filter},
            {"skipped", skipped_json(e.skipped)}};
  if (o.stream_lag >= 0) j["stream"] = {{"lag_frames", o.stream_lag}, {"pitch_lookahead_frames", o.pitch_lookahead < 0 ? o.stream_lag : o.pitch_lookahead}};
  if (!run.target_notes.empty()) j["normalization"] = {{"mode", pipeline::to_string(run.model.normalization)}, {"targets", run.target_notes}};
  if (const auto& a = run.model.adaptation) j["adaptation"] = adaptation_json(*a, run.model.front_end.audio.framing.frame_rate);
  for (const auto& g : score_groups(run.model, e))
    for (std::size_t i = 0; i < g.names.size(); ++i) {
      const auto k = Eigen::Index(i);
      j[g.key][g.names[i]] = {{"cc", g.evaluation->pooled.correlation(k)}, {"nmse", g.evaluation->pooled.nmse(k)},
                              {"cc_sentence_mean", g.evaluation->sentence_mean.correlation(k)},
                              {"nmse_sentence_mean", g.evaluation->sentence_mean.nmse(k)}};
      if (g.evaluation == &e.articulators) j[g.key][g.names[i]]["roughness"] = e.roughness(k);
    }
  if (!o.out.empty()) j["output"] = o.out;
  return j;
}

// The tables on standard output.
void print_eval(const EvalOptions& o, const EvalRun& run) {
  const pipeline::AvEvaluation& e = run.scores;
  print_line(fmt::format("eval: {} (split {}{}){}", count_of(e.ids.size(), "utterance"), o.corpus.split,
                         e.skipped.empty() ? "" : fmt::format(", {} skipped", e.skipped.size()),
                         o.mean_filter ? ", 3-frame mean filter" : "")
                         + (o.stream_lag >= 0 ? fmt::format(", streamed with a lag of {} frames and a pitch look-ahead of {}", o.stream_lag,
                                                            o.pitch_lookahead < 0 ? o.stream_lag : o.pitch_lookahead)
                                              : ""));
  for (const auto& [speaker, note] : run.target_notes)
    print_line(fmt::format("eval: {} normalisation, speaker {}: {}", pipeline::to_string(run.model.normalization), speaker, note));
  if (const auto& a = run.model.adaptation)
    print_line(fmt::format("eval: adapted by {} on {}: log-likelihood per frame {:.4f} → {:.4f}", describe(*a), a->source,
                           a->log_likelihood_before, a->log_likelihood_after));
  const auto groups = score_groups(run.model, e);
  for (const auto& g : groups) {
    print_line(fmt::format("\n{}\n{:<16} {:>10} {:>10} {:>12} {:>12}", g.title, "", "CC", "NMSE", "CC sent.", "NMSE sent."));
    for (std::size_t i = 0; i < g.names.size(); ++i) {
      const auto k = Eigen::Index(i);
      print_line(fmt::format("{:<16} {:>10.4f} {:>10.4f} {:>12.4f} {:>12.4f}", g.names[i], g.evaluation->pooled.correlation(k),
                             g.evaluation->pooled.nmse(k), g.evaluation->sentence_mean.correlation(k), g.evaluation->sentence_mean.nmse(k)));
    }
  }
  std::string rough;
  for (std::size_t i = 0; i < groups.front().names.size(); ++i) rough += fmt::format(" {} {:.3f}", groups.front().names[i], e.roughness(Eigen::Index(i)));
  print_line(fmt::format("\nroughness (predicted over measured mean squared second difference):{}", rough));
  print_line("\n(CC, NMSE: pooled over the split's frames; sent.: mean over its sentences)");
  if (!o.out.empty()) print_line(fmt::format("eval: wrote {}", o.out));
}

void run_eval(const EvalOptions& o, const Output& output) {
  io::refuse_output_over_input("eval", o.out, o.model, "model");
  io::refuse_output_over_input("eval", o.out, o.corpus.manifest, "manifest");
  check_eval_options(o);
  const EvalRun run = compute_eval(o, output);
  if (!pipeline::Processes::world().root()) return;  // every rank scored; rank 0 writes
  if (!o.out.empty()) io::write_file_atomically(o.out, eval_csv(run));
  if (output.json) print_json(eval_json(o, run));
  else print_eval(o, run);
}

// ---- synth ----

struct SynthOptions {
  CorpusOptions corpus;
  std::string model, out, out_dir;
  std::vector<std::string> audio;
  bool mean_filter = false;
  std::string target_speaker;
};

void run_synth(const SynthOptions& o, const Output& output) {
  const char* who = "synth";
  if (o.audio.empty() == !o.corpus.given())
    fail("synth: give --audio FILE… or a corpus (--stem-e2va DIR or --manifest FILE, with --split/--utterance), not both");
  io::refuse_output_over_input(who, o.out, o.model, "model");
  for (const auto& a : o.audio) io::refuse_output_over_input(who, o.out, a, "audio");
  const pipeline::AvModel model = pipeline::load_av_model(o.model);
  const pipeline::TargetStatistics target = resolve_target(model, o.target_speaker, who);
  const std::string target_note = model.describe(target);
  if (!target_note.empty() && !output.quiet && !output.json)
    print_line(fmt::format("synth: {} normalisation: {}", pipeline::to_string(model.normalization), target_note));
  // What to synthesise.
  std::vector<pipeline::Recording> recordings;
  std::vector<pipeline::SkippedUtterance> skipped;
  const bool from_corpus = o.corpus.given();
  std::optional<pipeline::Corpus> corpus;
  if (from_corpus) {
    corpus = o.corpus.corpus();
    for (const auto& u : o.corpus.select(*corpus, who)) recordings.push_back(pipeline::utterance_recording(*corpus, u));
  } else {
    std::set<std::string> ids;
    for (const auto& a : o.audio) {
      const std::string id = std::filesystem::path(a).stem().string();
      if (!ids.insert(id).second) fail("synth: two audio files named '{}' would write the same {}.csv", id, id);
      recordings.push_back(pipeline::file_recording(id, a));
    }
  }
  const bool one_file = recordings.size() == 1 && !from_corpus && o.out_dir.empty();
  if (!one_file && o.out_dir.empty())
    fail("synth: {} recordings: give --out-dir DIR (one CSV per utterance and summary.csv)", recordings.size());
  if (!one_file && !o.out.empty()) fail("synth: -o names one output file; with several recordings give --out-dir DIR");
  const bool to_stdout = one_file && (o.out.empty() || o.out == "-");

  // Synthesis, in parallel; nothing is written unless every named file worked.
  // Under mpirun the recordings are shared out over the ranks; rank 0 gets every result and writes.
  pipeline::Processes& processes = pipeline::Processes::world();
  std::vector<pipeline::SynthesisResult> results =
      pipeline::synthesize_recordings(model, recordings, o.mean_filter, o.corpus.threads, target, &processes);
  if (!processes.root()) return;
  std::vector<const pipeline::SynthesisResult*> done;
  for (const auto& r : results) {
    if (!r.warning.empty()) warn(who, r.warning);
    if (r.prediction) {
      done.push_back(&r);
      continue;
    }
    if (!from_corpus || o.corpus.policy.strict) fail("{}", r.error);
    skipped.push_back({r.id, r.error});
    warn(who, fmt::format("skipping {}: {}", r.id, r.error));
  }
  if (done.empty()) fail("synth: {} could be synthesised", results.size() == 1 ? "the utterance" : fmt::format("none of the {} utterances", results.size()));

  const double rate = model.front_end.audio.framing.frame_rate;
  auto report_json = [&](const pipeline::SynthesisResult& r, const std::string& file) {
    const auto frames = r.prediction->components.rows();
    json j = {{"utterance", r.id}, {"source", r.source}, {"frames", frames}, {"seconds", double(frames) / rate},
              {"method", hmm::to_string(model.mapper.method)}};
    if (!target_note.empty()) j["normalization"] = {{"mode", pipeline::to_string(model.normalization)}, {"statistics", target_note}};
    if (hmm::refines(model.mapper.method))
      j["hmmi"] = {{"iterations", r.report.hmmi_iterations}, {"converged", r.report.hmmi_converged},
                   {"decreases", r.report.hmmi_decreases}, {"log_likelihoods", r.report.log_likelihoods}};
    if (!file.empty()) j["output"] = file;
    return j;
  };
  if (one_file) {
    const auto& r = *done.front();
    const std::string csv = trajectory_csv(model, *r.prediction);
    if (to_stdout) {
      write_stdout(csv);
      return;
    }
    io::write_file_atomically(o.out, csv);
    if (output.json) print_json(report_json(r, o.out));
    else if (!output.quiet) print_line(fmt::format("synth: {} frames written to {}", r.prediction->components.rows(), o.out));
    return;
  }
  for (const auto* r : done)
    if (r->id == "summary") fail("synth: utterance 'summary' would be overwritten by {}/summary.csv; rename it", o.out_dir);
  std::error_code ec;
  const bool made_folder = !std::filesystem::exists(o.out_dir, ec);
  std::filesystem::create_directories(o.out_dir, ec);
  if (ec) fail("{}: cannot create the output folder: {}", o.out_dir, ec.message());
  // Every file, or none (the folder too, when synth made it).
  std::vector<std::pair<std::filesystem::path, std::string>> files;
  std::string summary = "utterance,source,frames,seconds,hmmi_iterations,hmmi_converged,hmmi_decreases,log_likelihood,output\n";
  for (const auto* r : done) {
    const std::string file = (std::filesystem::path(o.out_dir) / (r->id + ".csv")).string();
    files.emplace_back(file, trajectory_csv(model, *r->prediction));
    const auto frames = r->prediction->components.rows();
    const auto& ll = r->report.log_likelihoods;
    summary += fmt::format("{},{},{},{:.4f},{},{},{},{},{}\n", io::csv_field(r->id), io::csv_field(r->source), frames, double(frames) / rate,
                           r->report.hmmi_iterations, r->report.hmmi_converged ? 1 : 0, r->report.hmmi_decreases,
                           ll.empty() ? std::string() : fmt::format("{:.10g}", ll.back()), io::csv_field(file));
  }
  const std::string summary_file = (std::filesystem::path(o.out_dir) / "summary.csv").string();
  files.emplace_back(summary_file, summary);
  try {
    io::write_files_atomically(files);
  } catch (const Error&) {
    if (made_folder) std::filesystem::remove(o.out_dir, ec);
    throw;
  }
  if (output.json)
    for (std::size_t i = 0; i < done.size(); ++i) print_json(report_json(*done[i], files[i].first.string()));
  if (output.json)
    print_json({{"synthesised", done.size()}, {"skipped", skipped_json(skipped)}, {"out_dir", o.out_dir}, {"summary", summary_file}});
  else if (!output.quiet)
    print_line(fmt::format("synth: {} written to {} ({} skipped); summary in {}", count_of(done.size(), "utterance"), o.out_dir, skipped.size(),
                           summary_file));
}

}  // namespace

void add_av_commands(CLI::App& app, const Output& output) {
  auto t = std::make_shared<TrainOptions>();
  CLI::App* train = app.add_subcommand("train", "Train an audio-to-visual mapper on a corpus split");
  add_corpus_options(train, t->corpus, {"train"});
  train->add_option("--method", t->method, "rhmm | lms | hmmi | lms-mlpg | hmmi-mlpg");
  train->add_option("--features", t->model.features, "pp | lpc | lsf | mfcc | pcbf | comb | lda");
  train->add_option("--context", t->context, "Tapped-delay context (on | off)");
  train->add_option("--states,-N", t->model.mapper.states, "HMM states");
  train->add_option("--mixtures,-M", t->model.mapper.mixtures, "Gaussians per state");
  train->add_option("--cov", t->covariance, "full | diag");
  train->add_option("--iterations", t->iterations, "Baum-Welch iteration cap");
  train->add_option("--tol", t->tolerance, "Relative log-likelihood change that counts as converged");
  train->add_option("--precision", t->precision,
                    "Training's natural-form densities in double | single (float products; statistics in double) | mixed "
                    "(single until converged, then double until converged again); synthesis stays double");
  add_regularization_options(train, t->regularization);
  add_bounded_density_options(train, t->bounded);
  train->add_option("--block-frames", t->block_frames,
                    "Frames a statistics block holds at least (default 8192): the unit of work an MPI rank gets; the model's last "
                    "bits change with it, not with the number of ranks");
  train->add_option("--normalize", t->normalize,
                    "none | speaker (audio and visual per speaker) | utterance (audio per utterance, visual per speaker)");
  train->add_option("--sat", t->model.sat.rounds,
                    "Speaker-adaptive training: rounds of a CMLLR transform per training speaker, then the mapper trained again "
                    "on the transformed audio (pooled speakers; 0: none)");
  train->add_option("--sat-form", t->sat_form, "The training speakers' CMLLR transforms: diagonal | full | block | bias");
  train->add_flag("--vtln", t->vtln,
                  "Warp each training speaker (pooled speakers): its VTLN warp under the model trained unwarped, then everything "
                  "trained again on the warped features");
  train->add_option("--vtln-warps", t->vtln_warps, "The training speakers' grid of warp factors: LOW,HIGH,STEP")->delimiter(',')->expected(3);
  train->add_option("--seed", t->model.mapper.initialization.seed, "k-means++ seed (also of LDA's codebook)");
  train->add_option("--lda-dims", t->model.lda_dims, "LDA dimensions (features lda)");
  train->add_option("--lda-codewords", t->model.lda_codewords, "k-means codewords that are LDA's classes");
  train->add_option("--pca-components", t->model.pca_components, "Visual PCA components");
  add_front_end_options(train, t->front_end);
  train->add_option("-o,--output", t->out, "Model file (.npz)")->required();
  train->callback([t, &output] { run_train(*t, output); });

  auto e = std::make_shared<EvalOptions>();
  CLI::App* eval = app.add_subcommand("eval", "CC and NMSE of a model on a corpus split: articulators, visual channels, PCA components");
  eval->add_option("--model", e->model, "Model file")->required();
  add_corpus_options(eval, e->corpus, {"test"});
  eval->add_flag("--mean-filter", e->mean_filter, "3-frame mean filter on the predictions (paper Fig. 4)");
  eval->add_option("--stream-lag", e->stream_lag, "Score what avmap stream writes with this lag (frames), from the recordings")
      ->check(CLI::Range(0, 100000000));
  eval->add_option("--pitch-lookahead", e->pitch_lookahead, "With --stream-lag: the stream's pitch look-ahead (default: the lag)")
      ->check(CLI::Range(0, 100000000));
  eval->add_option("--target-split", e->target_split,
                   "A speaker-normalised model: each evaluated speaker's statistics from its utterances of this split (a neutral "
                   "recording); default: the model's own of a training speaker");
  eval->add_flag("--unknown-target", e->unknown_target,
                 "A speaker-normalised model: treat every speaker as unknown (audio per utterance, the training speakers' average visual frame)");
  eval->add_option("--adapt-split", e->adapt_split,
                   "Adapt the model to the evaluated speaker on its audio of this split (CMLLR; its motion is not read), then score");
  add_adaptation_options(eval, e->adaptation);
  eval->add_option("-o,--output", e->out, "CSV of per-utterance, pooled and sentence-mean scores");
  eval->callback([e, &output] { run_eval(*e, output); });  // every rank: the predictions are shared out

  auto s = std::make_shared<SynthOptions>();
  CLI::App* synth = app.add_subcommand("synth", "Predict visual trajectories for audio files or a corpus split");
  synth->add_option("--model", s->model, "Model file")->required();
  synth->add_option("--audio", s->audio, "Audio files (comma-separated, or the option repeated)")->delimiter(',');
  add_corpus_options(synth, s->corpus, {"test", true, true, true, false});
  synth->add_flag("--mean-filter", s->mean_filter, "3-frame mean filter on the predictions (paper Fig. 4)");
  add_target_option(synth, s->target_speaker);
  synth->add_option("-o,--output", s->out, "CSV file for one recording (default: standard output)");
  synth->add_option("--out-dir", s->out_dir, "Folder for one CSV per utterance and summary.csv");
  synth->callback([s, &output] { run_synth(*s, output); });  // every rank: the recordings are shared out
}

}  // namespace avmap::apps
