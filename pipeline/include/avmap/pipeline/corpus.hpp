// Corpus descriptions: utterances with their audio and motion files,
// speaker, text, take and a named split; the visual layout of the corpus
// (which motion channels form the visual vector, and how its articulators are
// measured); manifests on disk; and the loading and checking of one utterance.
//
// Manifest (JSON, documented with an example per format in the README):
//   {"name": "my-corpus",                     optional; default: the file's stem
//    "motion_format": "stem-e2va" | "mview" | "mocha" | "xrmb" | "csv",
//    "motion_rate": 100,                      Hz; csv only (required there)
//    "speaker": "S1",                         optional default speaker of the utterances
//    "layout": {"channels": ["UL_y", …],      optional for the built-in formats, required for csv
//               "articulators": [{"name": "MH", "plus": "UL_y", "minus": "LL_y"}, …]},
//    "utterances": [{"id": "…", "audio": "a.wav", "motion": "a.ema",
//                    "speaker": "…", "text": "…", "take": "…", "split": "train"}, …]}
// Paths are relative to the manifest's folder unless absolute. An utterance
// needs "id" and "motion", and "audio" except for mview (audio in the MAT
// file); "split" defaults to "train", "speaker" to the manifest's "speaker"
// or else its name. Unknown keys are refused (a misspelt key is never
// silently ignored).
#pragma once

#include "avmap/features/visual.hpp"
#include "avmap/io/audio.hpp"
#include "avmap/io/motion.hpp"

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace avmap::pipeline {

// The visual vector of a corpus: its channels, in order, and its
// articulators, each the difference of two of those channels (so that truth
// and prediction measure them the same way).
struct VisualLayout {
  std::vector<std::string> channels;
  struct Articulator {
    std::string name, plus, minus;
    bool operator==(const Articulator&) const = default;
  };
  std::vector<Articulator> articulators;
  bool operator==(const VisualLayout&) const = default;
};

// The built-in layouts (throws for csv, which has none):
//   stem-e2va: UL, LL, LC, RC × {x, y, z} (12 values). Axes from the data
//     (CXYF and DPM, 4 files): UL − LL is largest and most variable along z
//     (mean 34–38 mm, sd 3–6), the lip corners are ~60 mm apart along y, so
//     z is vertical and y lateral: MH = UL_z − LL_z, MW = LC_y − RC_y. No jaw
//     sensor: no CH.
//   mocha: UL, LL, LI, UI × {x, y}; MH = UL_y − LL_y, CH = UI_y − LI_y (upper
//     minus lower incisor, i.e. jaw opening); no lip corners: no MW.
//   xrmb: UL, LL, MNI × {x, y}; MH = UL_y − LL_y; no MW; no CH (no upper-
//     incisor pellet).
//   mview: UL, LL, ML, JAW × {x, y, z}; MH = UL_z − LL_z, CH = UL_z − JAW_z
//     (one lip corner only: no MW).
VisualLayout builtin_layout(std::string_view motion_format);

// Throws naming `where` unless the layout has channels, no repeated channel
// or articulator name, and every articulator's channels in the visual vector.
void validate(const VisualLayout& layout, std::string_view where);

// The articulators as columns of the visual vector (layout validated).
std::vector<features::ArticulatorDefinition> articulator_definitions(const VisualLayout& layout);
std::vector<std::string> articulator_names(const VisualLayout& layout);

// The motion formats avmap reads.
const std::vector<std::string>& motion_formats();

struct Utterance {
  std::string id;
  std::filesystem::path audio;  // empty for mview: the audio inside the motion file
  std::filesystem::path motion;
  std::string speaker;
  std::string text;
  std::string take;
  std::string split = "train";  // "train", "validation", "test" (or any name)
};

struct Corpus {
  std::string name;
  std::string motion_format;
  double motion_rate = 0.0;  // csv only
  VisualLayout layout;
  std::vector<Utterance> utterances;
  std::vector<std::string> notes;  // files seen but not taken as utterances, and why

  // The utterances of one split (empty: every split) of the given speakers
  // (empty: all), in corpus order.
  std::vector<Utterance> select(std::string_view split, const std::vector<std::string>& speakers = {}) const;
  // Distinct splits and speakers, in order of first appearance.
  std::vector<std::string> splits() const;
  std::vector<std::string> speakers() const;
};

// The speakers whose utterances a selection names: "A", "A+B" (pooled) or
// "all" (every speaker: empty). The same spelling in every command: a sweep
// takes one selection per grid value, the one-model commands (train, eval,
// synth, …) the union of the selections they are given.
std::vector<std::string> speakers_of(const std::string& selection);

// The utterances of `split` (empty: every split) of the speakers the
// selections name (speakers_of; empty: every speaker), restricted to
// `ids` when given, in corpus order. Throws avmap::Error naming `who` on a
// speaker, split or id the corpus does not have (listing the valid ones) and
// when nothing is selected.
std::vector<Utterance> select_utterances(const Corpus& corpus, std::string_view split, const std::vector<std::string>& speakers,
                                         const std::vector<std::string>& ids, std::string_view who);

// Throws avmap::Error naming the file on malformed JSON, unknown formats or
// keys, missing fields, an invalid layout or duplicate ids.
Corpus load_manifest(const std::filesystem::path& path);
// Paths are written relative to the manifest's folder where they lie under it.
void save_manifest(const std::filesystem::path& path, const Corpus& corpus);

// The STEM-E2VA layout under `root` (wavfiles/<id>.wav, matfiles/<id>.mat),
// any speaker, ids <speaker><emotion><text> (emotion NE, IJ, MJ, IA, MA, IS,
// MS; text two digits), with the split of the data README: train = texts
// 01–12 in the six non-neutral emotions, validation = texts 01–12 in NE,
// test = texts 13 and above in all seven. speaker = the prefix, take = the
// emotion, text = the digits. A WAV without its MAT file stays an
// utterance (its loading reports the missing file); other names are notes.
Corpus stem_e2va(const std::filesystem::path& root);

// A generic folder of audio + motion pairs, matched by file stem (searched
// recursively): motion files by the format's extension (.mat for
// stem-e2va and mview, .ema for mocha, .txy for xrmb, .csv for csv), audio
// by libsndfile's (.wav, .flac, …; mview needs none). Unpaired files become
// notes. Split rules are (split, ECMAScript regex) pairs tried in order on
// the id, the first full match deciding; unmatched ids get default_split.
// speaker_pattern, when given, is a regex whose first capture group (searched
// in the id) is the speaker; otherwise every utterance gets `speaker` (or
// the corpus name).
struct FolderManifestOptions {
  std::filesystem::path folder;
  std::string motion_format;
  double motion_rate = 0.0;
  std::optional<VisualLayout> layout;
  std::string name;
  std::string speaker;
  std::string speaker_pattern;
  std::vector<std::pair<std::string, std::string>> split_rules;
  std::string default_split = "train";
};
Corpus folder_corpus(const FolderManifestOptions& options);

// ---- One utterance ----

// The motion of an utterance in the corpus's format (and, for mview, the
// audio inside it when `embedded_audio` is given).
io::Motion read_motion(const Corpus& corpus, const Utterance& utterance, io::Audio* embedded_audio = nullptr);
// Its audio (from the motion file for mview), at its own rate.
io::Audio read_utterance_audio(const Corpus& corpus, const Utterance& utterance);

// The duration check of the corpus policy: a message naming both files and
// durations when they differ by more than `tolerance` seconds.
std::optional<std::string> duration_mismatch(const Utterance& utterance, double audio_seconds, double motion_seconds,
                                             double tolerance);

// Audio (resampled to `audio_rate`; 0: its own rate) and motion, both cut to
// the shorter duration. Throws avmap::Error naming the utterance on
// unreadable files or a duration mismatch beyond `tolerance`.
struct LoadedUtterance {
  io::Audio audio;
  io::Motion motion;
  double audio_seconds = 0.0, motion_seconds = 0.0;  // before cutting
  double source_rate = 0.0;                          // the audio's own sample rate, before any resampling
};
LoadedUtterance load_utterance(const Corpus& corpus, const Utterance& utterance, double audio_rate, double tolerance = 0.05);

// The layout's channels of `motion`, in order (throws naming `where` if one is absent).
RowMatrix select_channels(const io::Motion& motion, const std::vector<std::string>& names, std::string_view where);

}  // namespace avmap::pipeline
