// --target-speaker, shared by synth and stream: which speaker a normalised
// model predicts for (speaker_normalization.hpp).
#pragma once

#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/av_model.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <string>
#include <vector>

namespace avmap::apps {

inline void add_target_option(CLI::App* command, std::string& target_speaker) {
  command->add_option("--target-speaker", target_speaker,
                      "A speaker-normalised model: predict with the statistics it has of this training speaker (default: the audio's "
                      "own and the training speakers' average visual frame)");
}

// The target `name` selects; throws naming `who` when the model is not normalised or has no such speaker.
inline pipeline::TargetStatistics resolve_target(const pipeline::AvModel& model, const std::string& name, std::string_view who) {
  if (name.empty()) return {};
  if (model.normalization == pipeline::Normalization::none)
    fail("{}: --target-speaker is for a speaker-normalised model (train --normalize speaker); this one is not", who);
  if (!model.statistics_of(name)) {
    std::vector<std::string> known;
    for (const auto& s : model.speakers) known.push_back(s.speaker);
    fail("{}: the model has no statistics of speaker '{}' (it has {})", who, name, fmt::join(known, ", "));
  }
  return model.known_target(name);
}

}  // namespace avmap::apps
