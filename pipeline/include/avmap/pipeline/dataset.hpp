// A corpus split as frame-synchronous streams at the video rate: the audio
// feature sets of every utterance, its visual vector (the layout's lip and
// jaw coordinates) and its measured articulators, loaded in parallel and
// cached on disk when a cache folder is given.
#pragma once

#include "avmap/features/audio_features.hpp"
#include "avmap/pipeline/corpus.hpp"

#include <filesystem>
#include <string>
#include <vector>

namespace avmap::pipeline {

struct DatasetOptions {
  double sample_rate = 16000.0;  // analysis rate of the audio
  features::AudioFeatureOptions audio;  // audio.framing.frame_rate is the video rate
  double tolerance = 0.05;       // audio/motion duration mismatch allowed (s)
  std::filesystem::path cache;   // empty: no cache
  int threads = 0;
};

struct UtteranceStreams {
  std::string id;
  features::AudioFeatures audio;   // T frames
  RowMatrix visual;                // T × visual channels (mm)
  RowMatrix articulators;          // T × articulators (mm)
};

// In the order given; throws avmap::Error naming the utterance on any problem.
std::vector<UtteranceStreams> load_streams(const Corpus& corpus, const std::vector<Utterance>& utterances,
                                           const DatasetOptions& options = {});

}  // namespace avmap::pipeline
