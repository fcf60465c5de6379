// avmap features: dump a feature set of one utterance (or audio file) as CSV.
#include "commands.hpp"

#include "avmap/features/audio_features.hpp"
#include "avmap/pipeline/dataset.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>

#include <cstdio>
#include <memory>

namespace avmap::apps {
namespace {

struct FeaturesOptions {
  std::string stem;       // STEM-E2VA root
  std::string manifest;   // or a manifest
  std::string utterance;  // id
  std::string audio;      // or a bare audio file
  std::string set = "comb";
  bool context = true;
  double sample_rate = 16000.0;
  double frame_rate = 60.0;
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
  pipeline::DatasetOptions data;
  data.sample_rate = o.sample_rate;
  data.audio.framing.frame_rate = o.frame_rate;
  const bool visual = o.set == "visual" || o.set == "articulators";
  pipeline::UtteranceStreams streams;
  std::vector<std::string> visual_names, articulator_names;
  if (!o.audio.empty()) {
    if (visual) fail("features: set '{}' needs an utterance with motion, not a bare audio file", o.set);
    const io::Audio audio = io::read_audio(o.audio, o.sample_rate);
    const Eigen::Index frames = features::frame_count(audio.samples.size(), audio.sample_rate, o.frame_rate);
    streams.audio = features::compute_audio_features(audio.samples, audio.sample_rate, frames, data.audio);
  } else {
    if (o.utterance.empty()) fail("features: give --utterance ID (with --stem-e2va or --manifest) or --audio FILE");
    const pipeline::Corpus corpus = !o.manifest.empty() ? pipeline::load_manifest(o.manifest)
                              : !o.stem.empty()   ? pipeline::stem_e2va(o.stem)
                                                  : (fail("features: give --stem-e2va ROOT or --manifest FILE"), pipeline::Corpus{});
    std::vector<pipeline::Utterance> chosen;
    for (const auto& c : corpus.utterances)
      if (c.id == o.utterance) chosen.push_back(c);
    if (chosen.empty()) fail("features: no utterance '{}' in {}", o.utterance, corpus.name);
    streams = std::move(pipeline::load_streams(corpus, chosen, data).front());
    const pipeline::VisualLayout layout = pipeline::visual_layout(corpus.motion_format);
    visual_names = layout.channels;
    for (const auto& a : layout.articulators) articulator_names.push_back(a.name);
  }
  RowMatrix values;
  std::vector<std::string> names;
  if (o.set == "visual") {
    values = streams.visual;
    names = visual_names;
  } else if (o.set == "articulators") {
    values = streams.articulators;
    names = articulator_names;
  } else {
    const features::FeatureSet set = features::parse_feature_set(o.set, "features");
    const auto& a = data.audio;
    values = features::feature_matrix(streams.audio, set, o.context, a.context);
    if (set == features::FeatureSet::comb) {
      for (const char* part : {"pp", "lpc", "lsf", "mfcc", "pcbf"}) {
        const auto n = column_names(part, std::string(part) == "pp" ? 2 : a.order, true, a.context);
        names.insert(names.end(), n.begin(), n.end());
      }
    } else {
      names = column_names(o.set, values.cols() / (o.context ? 3 : 1), o.context, a.context);
    }
  }
  std::string csv = "frame,time";
  for (const auto& n : names) csv += "," + n;
  csv += "\n";
  for (Eigen::Index t = 0; t < values.rows(); ++t) {
    csv += fmt::format("{},{:.6f}", t, double(t) / o.frame_rate);
    for (Eigen::Index c = 0; c < values.cols(); ++c) csv += fmt::format(",{:.8g}", values(t, c));
    csv += "\n";
  }
  if (o.out.empty() || o.out == "-") std::fwrite(csv.data(), 1, csv.size(), stdout);
  else io::write_file_atomically(o.out, csv);
  if (!o.out.empty() && o.out != "-" && !output.quiet)
    std::printf("features: %lld frames × %lld values (%s) written to %s\n", (long long)values.rows(), (long long)values.cols(),
                o.set.c_str(), o.out.c_str());
}

}  // namespace

void add_features_command(CLI::App& app, const Output& output) {
  auto o = std::make_shared<FeaturesOptions>();
  CLI::App* c = app.add_subcommand("features", "Dump a feature set of one utterance as CSV");
  c->add_option("--stem-e2va", o->stem, "STEM-E2VA folder (wavfiles/, matfiles/)");
  c->add_option("--manifest", o->manifest, "Corpus manifest (JSON)");
  c->add_option("--utterance", o->utterance, "Utterance id");
  c->add_option("--audio", o->audio, "Or: an audio file (audio feature sets only)");
  c->add_option("--set", o->set, "pp | lpc | lsf | mfcc | pcbf | comb | visual | articulators");
  c->add_option("--context", o->context, "Tapped-delay context ±5 frames (true/false)");
  c->add_option("--sample-rate", o->sample_rate, "Analysis sample rate (Hz)");
  c->add_option("--frame-rate", o->frame_rate, "Frames per second (the visual rate)");
  c->add_option("-o,--output", o->out, "CSV file (default: standard output)");
  c->callback([o, &output] { run_features(*o, output); });
}

}  // namespace avmap::apps
