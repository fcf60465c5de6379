// avmap train | synth | eval: the audio-to-visual mappers on real corpora.
#include "commands.hpp"
#include "corpus_options.hpp"

#include "avmap/pipeline/av_model.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <memory>

namespace avmap::apps {
namespace {

struct TrainOptions {
  CorpusOptions corpus;
  pipeline::AvModelOptions model;
  std::string method = "hmmi", covariance = "full", out;
  int iterations = 100;
  double tolerance = 1e-4;
};

void run_train(const TrainOptions& o, const Output& output) {
  if (o.model.mapper.states < 1) fail("train: --states must be at least 1, got {}", o.model.mapper.states);
  if (o.model.mapper.mixtures < 1) fail("train: --mixtures must be at least 1, got {}", o.model.mapper.mixtures);
  pipeline::AvModelOptions m = o.model;
  m.mapper.method = hmm::parse_mapping_method(o.method, "train");
  m.mapper.covariance = hmm::parse_covariance_type(o.covariance, "train");
  m.mapper.training.max_iterations = o.iterations;
  m.mapper.training.tolerance = o.tolerance;
  m.mapper.training.threads = o.corpus.threads;
  if (m.features != "lda") features::parse_feature_set(m.features, "train");
  const pipeline::Corpus corpus = o.corpus.corpus();
  const auto utterances = o.corpus.utterances(corpus);
  const pipeline::DatasetOptions data = o.corpus.dataset();
  if (!output.quiet && !output.json)
    std::printf("train: %zu utterances of %s (split %s%s); features %s%s; %s, N=%d, M=%d, %s covariance\n", utterances.size(),
                corpus.name.c_str(), o.corpus.split.c_str(), o.corpus.speaker.empty() ? "" : (", " + o.corpus.speaker).c_str(),
                m.features.c_str(), m.context ? " with context" : "", o.method.c_str(), m.mapper.states, m.mapper.mixtures,
                o.covariance.c_str());
  const auto streams = pipeline::load_streams(corpus, utterances, data);
  hmm::TrainingReport report;
  double elapsed = 0.0;
  const pipeline::AvModel model = pipeline::train_av_model(streams, corpus, data, m, [&](const hmm::IterationRecord& r) {
    if (output.json)
      std::printf("%s\n", nlohmann::json({{"iteration", r.iteration}, {"log_likelihood", r.log_likelihood}, {"relative_change", r.relative_change}, {"seconds", r.seconds}}).dump().c_str());
    else if (!output.quiet) {
      elapsed += r.seconds;
      const double eta = elapsed / r.iteration * (m.mapper.training.max_iterations - r.iteration);
      std::printf("iter %4d/%d  loglik %.10e  change %9.2e  %8.3f s  (at most %.0f s more)\n", r.iteration,
                  m.mapper.training.max_iterations, r.log_likelihood, r.relative_change, r.seconds, eta);
    }
    std::fflush(stdout);
  }, &report);
  pipeline::save_av_model(o.out, model);
  if (output.json)
    std::printf("%s\n", nlohmann::json({{"model", o.out}, {"iterations", report.iterations.size()}, {"converged", report.converged},
                                        {"seconds", report.seconds}}).dump().c_str());
  else
    std::printf("train: %s after %zu iterations (%.2f s); wrote %s\n", report.converged ? "converged" : "stopped at the cap",
                report.iterations.size(), report.seconds, o.out.c_str());
}

struct EvalOptions {
  CorpusOptions corpus;
  std::string model, out;
  bool mean_filter = false;
};

void run_eval(const EvalOptions& o, const Output& output) {
  const pipeline::AvModel model = pipeline::load_av_model(o.model);
  const pipeline::Corpus corpus = o.corpus.corpus();
  const auto utterances = o.corpus.utterances(corpus);
  pipeline::DatasetOptions data = o.corpus.dataset();
  data.sample_rate = model.sample_rate;
  data.audio.framing.frame_rate = model.frame_rate;
  const auto streams = pipeline::load_streams(corpus, utterances, data);
  const pipeline::AvEvaluation e = pipeline::evaluate_av_model(model, streams, o.mean_filter, o.corpus.threads);
  const auto& names = model.articulator_names;
  std::string csv = "utterance";
  for (const auto& n : names) csv += fmt::format(",cc_{0},nmse_{0}", n);
  csv += "\n";
  auto row = [&](const std::string& id, const features::Scores& s) {
    std::string line = id;
    for (std::size_t i = 0; i < names.size(); ++i) line += fmt::format(",{:.6f},{:.6f}", s.correlation(Eigen::Index(i)), s.nmse(Eigen::Index(i)));
    return line + "\n";
  };
  for (std::size_t i = 0; i < e.ids.size(); ++i) csv += row(e.ids[i], e.articulators.per_sentence[i]);
  csv += row("pooled", e.articulators.pooled);
  csv += row("sentence_mean", e.articulators.sentence_mean);
  if (!o.out.empty()) io::write_file_atomically(o.out, csv);
  if (output.json) {
    nlohmann::json j = {{"utterances", e.ids.size()}, {"split", o.corpus.split}};
    for (std::size_t i = 0; i < names.size(); ++i)
      j[names[i]] = {{"cc", e.articulators.pooled.correlation(Eigen::Index(i))}, {"nmse", e.articulators.pooled.nmse(Eigen::Index(i))},
                     {"cc_sentence_mean", e.articulators.sentence_mean.correlation(Eigen::Index(i))}};
    std::printf("%s\n", j.dump().c_str());
    return;
  }
  std::printf("eval: %zu utterances (split %s)%s\n", e.ids.size(), o.corpus.split.c_str(), o.mean_filter ? ", 3-frame mean filter" : "");
  std::printf("%-14s", "");
  for (const auto& n : names) std::printf("  CC %-5s NMSE %-5s", n.c_str(), n.c_str());
  std::printf("\n");
  for (const auto& [label, s] : {std::pair{"pooled", &e.articulators.pooled}, std::pair{"sentence mean", &e.articulators.sentence_mean}}) {
    std::printf("%-14s", label);
    for (std::size_t i = 0; i < names.size(); ++i)
      std::printf("  %8.4f %10.4f", s->correlation(Eigen::Index(i)), s->nmse(Eigen::Index(i)));
    std::printf("\n");
  }
  if (!o.out.empty()) std::printf("eval: wrote %s\n", o.out.c_str());
}

struct SynthOptions {
  std::string model, audio, out;
};

void run_synth(const SynthOptions& o, const Output& output) {
  const pipeline::AvModel model = pipeline::load_av_model(o.model);
  const io::Audio audio = io::read_audio(o.audio, model.sample_rate);
  features::AudioFeatureOptions a;
  a.framing.frame_rate = model.frame_rate;
  const Eigen::Index frames = features::frame_count(audio.samples.size(), audio.sample_rate, model.frame_rate);
  if (frames <= 2 * model.context_offset && model.context)
    fail("synth: {} is {} frames long, shorter than the ±{}-frame context", o.audio, frames, model.context_offset);
  const auto f = features::compute_audio_features(audio.samples, audio.sample_rate, frames, a);
  const pipeline::AvModel::Prediction p = model.predict(f);
  std::string csv = "frame,time";
  for (Eigen::Index c = 0; c < p.components.cols(); ++c) csv += fmt::format(",pc_{}", c + 1);
  for (const auto& n : model.visual_channels) csv += "," + n;
  for (const auto& n : model.articulator_names) csv += "," + n;
  csv += "\n";
  for (Eigen::Index t = 0; t < p.components.rows(); ++t) {
    csv += fmt::format("{},{:.6f}", t, double(t) / model.frame_rate);
    for (const RowMatrix* m : {&p.components, &p.positions, &p.articulators})
      for (Eigen::Index c = 0; c < m->cols(); ++c) csv += fmt::format(",{:.6g}", (*m)(t, c));
    csv += "\n";
  }
  if (o.out.empty() || o.out == "-") std::fwrite(csv.data(), 1, csv.size(), stdout);
  else io::write_file_atomically(o.out, csv);
  if (!o.out.empty() && o.out != "-" && !output.quiet) std::printf("synth: %lld frames written to %s\n", (long long)frames, o.out.c_str());
}

}  // namespace

void add_av_commands(CLI::App& app, const Output& output) {
  auto t = std::make_shared<TrainOptions>();
  CLI::App* train = app.add_subcommand("train", "Train an audio-to-visual mapper on a corpus split");
  add_corpus_options(train, t->corpus, "train");
  train->add_option("--method", t->method, "rhmm | lms | hmmi");
  train->add_option("--features", t->model.features, "pp | lpc | lsf | mfcc | pcbf | comb | lda");
  train->add_option("--context", t->model.context, "±5-frame context (true/false)");
  train->add_option("--states,-N", t->model.mapper.states, "HMM states");
  train->add_option("--mixtures,-M", t->model.mapper.mixtures, "Gaussians per state");
  train->add_option("--cov", t->covariance, "full | diag");
  train->add_option("--iterations", t->iterations, "Baum-Welch iteration cap");
  train->add_option("--tol", t->tolerance, "Relative log-likelihood change that counts as converged");
  train->add_option("--seed", t->model.mapper.initialization.seed, "k-means++ seed");
  train->add_option("-o,--output", t->out, "Model file (.npz)")->required();
  train->callback([t, &output] { run_train(*t, output); });

  auto e = std::make_shared<EvalOptions>();
  CLI::App* eval = app.add_subcommand("eval", "CC and NMSE of a model's articulators on a corpus split");
  eval->add_option("--model", e->model, "Model file")->required();
  add_corpus_options(eval, e->corpus, "test");
  eval->add_flag("--mean-filter", e->mean_filter, "3-frame mean filter on the predictions (paper Fig. 4)");
  eval->add_option("-o,--output", e->out, "CSV of per-utterance and pooled scores");
  eval->callback([e, &output] { run_eval(*e, output); });

  auto s = std::make_shared<SynthOptions>();
  CLI::App* synth = app.add_subcommand("synth", "Predict visual trajectories for an audio file");
  synth->add_option("--model", s->model, "Model file")->required();
  synth->add_option("--audio", s->audio, "Audio file")->required();
  synth->add_option("-o,--output", s->out, "CSV file (default: standard output)");
  synth->callback([s, &output] { run_synth(*s, output); });
}

}  // namespace avmap::apps
