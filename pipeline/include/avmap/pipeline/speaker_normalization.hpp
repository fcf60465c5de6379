// Speaker normalisation (SPEC §1.6): a mapper bound to its training speaker
// carries that speaker's sensor frame and voice. Each speaker's audio feature
// vectors and visual coordinates are standardised with its own mean and
// scale, the mapper is trained in that space, and its predictions are mapped
// back with the target speaker's statistics:
//   from a recording of the target (its audio and motion; e.g. a neutral
//   take), or the statistics the model has of it (a training speaker), and
//   when nothing is known, the audio's own (per utterance) and the training
//   speakers' average visual frame. Which was used is reported.
#pragma once

#include "avmap/features/transforms.hpp"

#include <map>
#include <optional>
#include <string>
#include <string_view>

namespace avmap::pipeline {

// none       one normaliser over all training audio, visual in mm (the paper's setting);
// speaker    audio and visual per speaker;
// utterance  audio per utterance (what a recording or a stream can estimate by itself), visual per speaker.
enum class Normalization { none, speaker, utterance };
std::string_view to_string(Normalization normalization) noexcept;
// "none" | "speaker" | "utterance"; throws naming `who`.
Normalization parse_normalization(std::string_view text, std::string_view who);

// One speaker's statistics: of its raw audio feature vectors (the feature set with its context, before
// LDA) and of its visual channels (mm), over `frames` frames.
struct SpeakerStatistics {
  std::string speaker;
  features::Normalizer audio, visual;
  long frames = 0;
};

// What is known of the speaker a prediction is for; `source` says where it came from ("DPM's validation
// split, 12 utterances", "the model's statistics of CXYF"). Either part may be unknown.
struct TargetStatistics {
  std::optional<features::Normalizer> audio, visual;
  std::string source;
};
// By speaker name; a speaker not in the map is unknown.
using TargetMap = std::map<std::string, TargetStatistics>;

}  // namespace avmap::pipeline
