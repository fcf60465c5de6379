// Corpus descriptions (manifests): utterances with their audio and motion
// files, speaker, text, take and a named split, and the loading of one
// utterance as frame-synchronous streams.
//
// Manifest (JSON): {"name": …, "motion_format": "stem-e2va" | "mview" |
// "mocha" | "xrmb" | "csv", "motion_rate": Hz (csv only), "utterances":
// [{"id", "audio", "motion", "speaker", "text", "take", "split"}]}; paths are
// relative to the manifest's folder unless absolute.
#pragma once

#include "avmap/io/audio.hpp"
#include "avmap/io/motion.hpp"

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

struct Utterance {
  std::string id;
  std::filesystem::path audio;
  std::filesystem::path motion;
  std::string speaker;
  std::string text;
  std::string take;
  std::string split;  // "train", "validation", "test" (or any name)
};

struct Corpus {
  std::string name;
  std::string motion_format;
  double motion_rate = 0.0;  // csv only
  std::vector<Utterance> utterances;

  // The utterances of one split (and speaker, when given), in manifest order.
  std::vector<Utterance> select(std::string_view split, std::string_view speaker = "") const;
};

// Throws avmap::Error naming the file on malformed JSON, unknown formats,
// missing fields or duplicate ids.
Corpus load_manifest(const std::filesystem::path& path);
void save_manifest(const std::filesystem::path& path, const Corpus& corpus);

// The STEM-E2VA sample release under `root` (wavfiles/, matfiles/), with the
// split of the data README: train = texts 01–12 in the six non-neutral
// emotions, validation = texts 01–12 in NE, test = texts 13–16 in all seven.
// speaker = emotion code (take), text = the two digits.
Corpus stem_e2va(const std::filesystem::path& root);

// One utterance's audio (resampled to audio_rate) and motion. When their
// durations differ by more than `tolerance` seconds the error names both
// files and durations; otherwise both are cut to the shorter one.
struct LoadedUtterance {
  io::Audio audio;
  io::Motion motion;
};
LoadedUtterance load_utterance(const Corpus& corpus, const Utterance& utterance, double audio_rate,
                               double tolerance = 0.05);

// Which motion channels form the visual vector of a corpus format, and how
// its articulators are measured (each the difference of two channels).
//   stem-e2va: UL, LL, LC, RC × {x, y, z} (12 values). Axes from the data
//     (CXYF and DPM, 4 files): UL − LL is largest and most variable along z
//     (mean 34–38 mm, sd 3–6), the lip corners are ~60 mm apart along y, so
//     z is vertical and y lateral: MH = UL_z − LL_z, MW = LC_y − RC_y. No jaw
//     sensor: no CH.
//   mocha: UL, LL, LI × {x, y}; MH = UL_y − LL_y, CH = UI_y − LI_y (upper
//     minus lower incisor); no lip corners: no MW.
//   xrmb: UL, LL, MNI × {x, y}; MH = UL_y − LL_y; no MW; CH not defined
//     (no upper-incisor reference).
//   mview: UL, LL, ML, JAW × {x, y, z}; MH = UL_z − LL_z, CH = UL_z − JAW_z
//     (one corner only: no MW).
struct VisualLayout {
  std::vector<std::string> channels;
  struct Articulator {
    std::string name, plus, minus;
  };
  std::vector<Articulator> articulators;
};
VisualLayout visual_layout(std::string_view motion_format);

// The articulators of `layout` whose two channels are in its visual vector,
// with their columns in it.
struct ArticulatorColumns {
  std::string name;
  Eigen::Index plus = 0, minus = 0;
};
std::vector<ArticulatorColumns> articulator_columns(const VisualLayout& layout);

// The named channels of `motion`, in order (throws naming `where` if one is absent).
RowMatrix select_channels(const io::Motion& motion, const std::vector<std::string>& names, std::string_view where);

}  // namespace avmap::pipeline
