// avmap adapt: a bundle adapted to a new voice from that voice's audio alone
// (pipeline/adaptation.hpp): audio files or a corpus selection in, the bundle
// with its constrained-MLLR transform out.
#include "adaptation_options.hpp"
#include "commands.hpp"
#include "corpus_options.hpp"
#include "output.hpp"
#include "target_options.hpp"

#include "avmap/io/audio.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/adaptation.hpp"
#include "avmap/pipeline/av_model_file.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace avmap::apps {
namespace {

struct AdaptCommandOptions {
  CorpusOptions corpus;
  std::string model, out;
  std::vector<std::string> audio;
  std::string target_speaker;
  AdaptationFlags adaptation;
};

void run_adapt(const AdaptCommandOptions& o, const Output& output) {
  const char* who = "adapt";
  if (o.audio.empty() == !o.corpus.given())
    fail("adapt: give --audio FILE… or a corpus (--stem-e2va DIR or --manifest FILE, with --speaker/--split/--utterance), not both");
  const pipeline::AdaptationOptions options = o.adaptation.resolve(who);
  io::refuse_output_over_input(who, o.out, o.model, "model");
  for (const auto& a : o.audio) io::refuse_output_over_input(who, o.out, a, "audio");
  pipeline::AvModel model = pipeline::load_av_model(o.model);
  const pipeline::TargetStatistics target = resolve_target(model, o.target_speaker, who);
  std::vector<pipeline::Recording> recordings;
  std::string what;
  std::optional<pipeline::Corpus> corpus;
  if (o.corpus.given()) {
    corpus = o.corpus.corpus();
    const auto utterances = o.corpus.select(*corpus, who);
    for (const auto& u : utterances) recordings.push_back(pipeline::utterance_recording(*corpus, u));
    const auto speakers = speakers_in(utterances);
    what = fmt::format("{} {} split", fmt::join(speakers, "+"), o.corpus.split);
  } else {
    for (const auto& a : o.audio) recordings.push_back(pipeline::file_recording(a, a));
    what = audio_files_in_words(o.audio);
  }
  pipeline::AdaptationOptions run = options;
  run.threads = o.corpus.threads;
  std::vector<std::string> warnings;
  model.adapt(pipeline::adapt_to_recordings(model, recordings, run, what, target, &warnings));
  for (const auto& w : warnings) warn(who, w);
  const double rate = model.front_end.audio.framing.frame_rate;
  pipeline::save_av_model(o.out, model);
  const pipeline::AudioAdaptation& a = *model.adaptation;
  if (output.json) {
    nlohmann::json j = adaptation_json(a, rate);
    j["model"] = o.model;
    j["output"] = o.out;
    print_json(j);
  } else if (!output.quiet) {
    print_line(fmt::format("adapt: {} on {}: log-likelihood per frame {:.4f} → {:.4f} in {} {}{}{}", describe(a), a.source,
                           a.log_likelihood_before, a.log_likelihood_after, a.iterations, a.iterations == 1 ? "iteration" : "iterations",
                           a.converged ? "" : " (iteration cap)", a.decreases ? fmt::format(", {} decreases", a.decreases) : ""));
    print_line(fmt::format("adapt: wrote {}", o.out));
  }
}

}  // namespace

void add_adapt_command(CLI::App& app, const Output& output) {
  auto o = std::make_shared<AdaptCommandOptions>();
  CLI::App* adapt = app.add_subcommand("adapt", "Adapt a model to a new voice from its audio alone (CMLLR of the audio input, MAP of the audio means)");
  adapt->add_option("--model", o->model, "Model file")->required();
  adapt->add_option("--audio", o->audio, "The new voice's audio files (comma-separated, or the option repeated)")->delimiter(',');
  add_corpus_options(adapt, o->corpus, {"validation", true, true, false, false});
  add_target_option(adapt, o->target_speaker);
  add_adaptation_options(adapt, o->adaptation);
  adapt->add_option("-o,--output", o->out, "The adapted model (.npz)")->required();
  adapt->callback(on_root([o, &output] { run_adapt(*o, output); }));
}

}  // namespace avmap::apps
