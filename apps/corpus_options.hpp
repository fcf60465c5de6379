// Options shared by the commands that read a corpus (--stem-e2va/--manifest,
// --speaker, --split, --utterance, the corpus policy, the cache, threads) and
// by those that set the audio front end.
#pragma once

#include "output.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/corpus.hpp"
#include "avmap/pipeline/dataset.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

namespace avmap::apps {

// "on"/"off" (also true/false, yes/no, 1/0), for --context.
inline bool parse_switch(const std::string& text, std::string_view who) {
  if (text == "on" || text == "1" || text == "true" || text == "yes") return true;
  if (text == "off" || text == "0" || text == "false" || text == "no") return false;
  fail("{}: --context takes on or off, got '{}'", who, text);
}

struct CorpusOptions {
  std::string stem, manifest;
  std::vector<std::string> speakers, utterances;
  std::string split;
  std::string cache;
  int threads = 0;
  pipeline::CorpusPolicy policy;

  bool given() const { return !stem.empty() || !manifest.empty(); }

  pipeline::Corpus corpus() const {
    if (!manifest.empty() && !stem.empty()) fail("give --stem-e2va DIR or --manifest FILE, not both");
    if (!manifest.empty()) return pipeline::load_manifest(manifest);
    if (!stem.empty()) return pipeline::stem_e2va(stem);
    fail("give --stem-e2va DIR or --manifest FILE");
  }

  // The selected utterances of `split` (the option's when empty): pipeline::select_utterances, whose
  // errors list the valid names.
  std::vector<pipeline::Utterance> select(const pipeline::Corpus& c, std::string_view who, std::string chosen_split = {}) const {
    if (chosen_split.empty()) chosen_split = split;
    return pipeline::select_utterances(c, chosen_split, speakers, utterances, who);
  }

  // Loading options with a progress line ("<who> features: n/N …").
  pipeline::DatasetOptions dataset(const pipeline::FrontEnd& front_end, const Output& output, std::string who) const {
    pipeline::DatasetOptions d;
    d.front_end = front_end;
    d.policy = policy;
    d.cache = cache;
    d.threads = threads;
    auto line = std::make_shared<ProgressLine>(output, who + " features");
    d.on_progress = [line](const pipeline::LoadProgress& p) { line->update(p.done, p.total, p.cached); };
    return d;
  }
};

// The distinct speakers of a selection, in order.
inline std::vector<std::string> speakers_in(const std::vector<pipeline::Utterance>& utterances) {
  std::vector<std::string> out;
  for (const auto& u : utterances)
    if (std::find(out.begin(), out.end(), u.speaker) == out.end()) out.push_back(u.speaker);
  return out;
}

// One warning line per damaged cache entry and per skipped utterance.
inline void report_dataset(const pipeline::Dataset& d, std::string_view who) {
  for (const auto& w : d.warnings) warn(who, w);
  for (const auto& s : d.skipped) warn(who, fmt::format("skipping {}: {}", s.id, s.reason));
}

inline nlohmann::json skipped_json(const std::vector<pipeline::SkippedUtterance>& skipped) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& s : skipped) j.push_back({{"id", s.id}, {"reason", s.reason}});
  return j;
}

struct CorpusFlags {
  std::string default_split;  // empty: no --split option
  bool speakers = true;
  bool utterances = true;
  bool policy = true;
  bool cache = true;
};

inline void add_corpus_options(CLI::App* c, CorpusOptions& o, const CorpusFlags& flags) {
  o.split = flags.default_split;
  c->add_option("--stem-e2va", o.stem, "STEM-E2VA folder (wavfiles/, matfiles/; any speaker)");
  c->add_option("--manifest", o.manifest, "Corpus manifest (JSON; see the README or `avmap corpus manifest`)");
  if (flags.speakers)
    c->add_option("--speaker", o.speakers, "Only these speakers' utterances (A, A+B or A,B: pooled; all: every speaker)")->delimiter(',');
  if (!flags.default_split.empty()) c->add_option("--split", o.split, "Split to use");
  if (flags.utterances) c->add_option("--utterance", o.utterances, "Only these utterance ids (comma-separated)")->delimiter(',');
  if (flags.policy) {
    c->add_option("--length-tolerance", o.policy.length_tolerance,
                  "Audio/motion duration mismatch allowed (s); beyond it an utterance is skipped")
        ->check(CLI::NonNegativeNumber);
    c->add_flag("--strict", o.policy.strict, "Make any unusable utterance an error instead of skipping it");
  }
  if (flags.cache) c->add_option("--cache", o.cache, "Feature cache folder");
  add_threads_option(c, o.threads);
}

// The audio front end (features/): every setting that shapes the features.
struct FrontEndOptions {
  pipeline::FrontEnd front_end;
  std::string window = "hamming";
  Eigen::Index fft_length = 0;

  pipeline::FrontEnd resolve(std::string_view who) const {
    pipeline::FrontEnd f = front_end;
    f.audio.framing.hamming = window == "hamming";
    f.audio.mfcc.fft_length = f.audio.pcbf.fft_length = fft_length;
    pipeline::validate(f, who);
    return f;
  }
};

inline void add_front_end_options(CLI::App* c, FrontEndOptions& o) {
  auto& f = o.front_end;
  auto& a = f.audio;
  c->add_option("--sample-rate", f.sample_rate, "Analysis sample rate (Hz; audio is resampled to it)");
  c->add_option("--frame-rate", a.framing.frame_rate, "Frames per second (the visual rate)");
  c->add_option("--window-hops", a.framing.window_hops, "Analysis window length in frame hops");
  c->add_option("--preemphasis", a.framing.preemphasis, "Pre-emphasis coefficient (0: off)");
  c->add_option("--window", o.window, "Analysis window: hamming | rectangular")->check(CLI::IsMember({"hamming", "rectangular"}));
  c->add_option("--lpc-order", a.order, "LPC and LSF order");
  c->add_option("--mfcc-coefficients", a.mfcc.coefficients, "MFCCs c1…cN");
  c->add_option("--mfcc-channels", a.mfcc.channels, "Mel filterbank channels");
  c->add_option("--mfcc-lifter", a.mfcc.lifter, "Cepstral lifter Q (0: off)");
  c->add_option("--pcbf-bands", a.pcbf.bands, "Bark critical bands (PCBF)");
  c->add_option("--fft-length", o.fft_length, "FFT length of MFCC and PCBF (0: the power of two above the window)");
  c->add_option("--f0-min", a.pitch.min_f0, "Lowest F0 (Hz)");
  c->add_option("--f0-max", a.pitch.max_f0, "Highest F0 (Hz)");
  c->add_option("--context-offset", a.context, "Tapped-delay context offset (frames): A(k) = [a(k−o), a(k), a(k+o)]");
}

}  // namespace avmap::apps
