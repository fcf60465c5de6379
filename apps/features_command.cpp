// avmap features: dump a feature set of one utterance (or audio file) as CSV.
#include "commands.hpp"
#include "corpus_options.hpp"
#include "output.hpp"

#include "avmap/features/audio_features.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/dataset.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <memory>

namespace avmap::apps {
namespace {

struct FeaturesOptions {
  CorpusOptions corpus;  // with --utterance ID
  FrontEndOptions front_end;
  std::string audio;     // or a bare audio file
  std::string set = "comb";
  std::string context = "on";
  std::string out;
};

std::vector<std::string> column_names(const std::string& base, Eigen::Index per_frame, bool context, int offset) {
  std::vector<std::string> names;
  for (int shift : context ? std::vector<int>{-offset, 0, offset} : std::vector<int>{0})
    for (Eigen::Index i = 1; i <= per_frame; ++i)
      names.push_back(shift == 0 ? fmt::format("{}_{}", base, i) : fmt::format("{}_{}@{:+d}", base, i, shift));
  return names;
}

void run_features(const FeaturesOptions& o, const Output& output) {
  const char* who = "features";
  io::refuse_output_over_input(who, o.out, o.audio, "audio");
  io::refuse_output_over_input(who, o.out, o.corpus.manifest, "manifest");
  const pipeline::FrontEnd front_end = o.front_end.resolve(who);
  const bool context = parse_switch(o.context, who);
  const bool visual = o.set == "visual" || o.set == "articulators";
  if (o.set == "lda") fail("features: 'lda' is fitted on a training split; dump 'comb' or train a model");
  const auto& sets = pipeline::feature_set_names();
  if (!visual && std::find(sets.begin(), sets.end(), o.set) == sets.end())
    fail("features: unknown set '{}' (expected one of pp, lpc, lsf, mfcc, pcbf, comb, visual, articulators)", o.set);
  features::AudioFeatures audio;
  RowMatrix values;
  std::vector<std::string> names;
  if (!o.audio.empty()) {
    if (o.corpus.given()) fail("features: give --audio FILE or a corpus utterance, not both");
    if (visual) fail("features: set '{}' needs an utterance with motion, not a bare audio file", o.set);
    audio = pipeline::extract_audio_features(front_end, io::read_audio(o.audio), o.audio);
  } else {
    if (o.corpus.utterances.size() > 1)
      fail("features: --utterance takes one id, got {} ({}); features dumps one utterance at a time", o.corpus.utterances.size(),
           fmt::join(o.corpus.utterances, ", "));
    if (o.corpus.utterances.empty()) fail("features: give --utterance ID (with --stem-e2va or --manifest) or --audio FILE");
    const pipeline::Corpus corpus = o.corpus.corpus();
    const auto chosen = o.corpus.select(corpus, who);
    pipeline::DatasetOptions data = o.corpus.dataset(front_end, output, who);
    data.on_progress = {};
    data.policy.strict = true;  // the one utterance asked for
    pipeline::Dataset d = pipeline::load_dataset(corpus, chosen, data, who);
    report_dataset(d, who);
    pipeline::UtteranceStreams& s = d.utterances.front();
    audio = std::move(s.audio);
    if (o.set == "visual") values = s.visual, names = corpus.layout.channels;
    if (o.set == "articulators") values = s.articulators, names = pipeline::articulator_names(corpus.layout);
  }
  if (!visual) {
    const features::FeatureSet set = features::parse_feature_set(o.set, who);
    const auto& a = front_end.audio;
    values = features::feature_matrix(audio, set, context, a.context);
    if (set == features::FeatureSet::comb) {
      for (const char* part : {"pp", "lpc", "lsf", "mfcc", "pcbf"}) {
        const auto n = column_names(part, pipeline::feature_dims(front_end, part, false, 0), context, a.context);
        names.insert(names.end(), n.begin(), n.end());
      }
    } else {
      names = column_names(o.set, pipeline::feature_dims(front_end, o.set, false, 0), context, a.context);
    }
  }
  std::string csv = "frame,time";
  for (const auto& n : names) csv += "," + n;
  csv += "\n";
  const double rate = front_end.audio.framing.frame_rate;
  for (Eigen::Index t = 0; t < values.rows(); ++t) {
    csv += fmt::format("{},{:.6f}", t, double(t) / rate);
    for (Eigen::Index c = 0; c < values.cols(); ++c) csv += fmt::format(",{:.8g}", values(t, c));
    csv += "\n";
  }
  if (o.out.empty() || o.out == "-") {
    write_stdout(csv);
    return;
  }
  io::write_file_atomically(o.out, csv);
  if (output.json)
    print_json({{"set", o.set}, {"frames", values.rows()}, {"values", values.cols()}, {"output", o.out}});
  else if (!output.quiet)
    print_line(fmt::format("features: {} frames × {} values ({}) written to {}", values.rows(), values.cols(), o.set, o.out));
}

}  // namespace

void add_features_command(CLI::App& app, const Output& output) {
  auto o = std::make_shared<FeaturesOptions>();
  CLI::App* c = app.add_subcommand("features", "Dump a feature set of one utterance (or audio file) as CSV");
  add_corpus_options(c, o->corpus, {"", false, true, true, true});
  c->add_option("--audio", o->audio, "Or: an audio file (audio feature sets only)");
  c->add_option("--set", o->set, "pp | lpc | lsf | mfcc | pcbf | comb | visual | articulators");
  c->add_option("--context", o->context, "Tapped-delay context (on | off)");
  add_front_end_options(c, o->front_end);
  c->add_option("-o,--output", o->out, "CSV file (default: standard output)");
  c->callback(on_root([o, &output] { run_features(*o, output); }));
}

}  // namespace avmap::apps
