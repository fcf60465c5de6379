// A corpus selection as frame-synchronous streams at the visual rate: the
// audio feature sets of every utterance, its visual vector (the layout's
// channels) and its articulators, loaded in parallel and cached on disk when
// a cache folder is given, under a corpus policy for bad utterances.
#pragma once

#include "avmap/features/audio_features.hpp"
#include "avmap/pipeline/corpus.hpp"
#include "avmap/pipeline/front_end.hpp"

#include <cstddef>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace avmap::pipeline {

// What to do with an utterance that cannot be used (unreadable audio or
// motion, a duration mismatch beyond the tolerance, too short for the
// context window, missing channels, NaN samples): skip it and say why, or,
// when strict, make it an error.
struct CorpusPolicy {
  double length_tolerance = 0.05;  // audio/motion duration mismatch allowed (s)
  bool strict = false;
};

struct LoadProgress {
  std::size_t done = 0, total = 0, cached = 0;
};

class Processes;

struct DatasetOptions {
  FrontEnd front_end;
  CorpusPolicy policy;
  std::filesystem::path cache;  // empty: no cache
  int threads = 0;              // 0: all cores
  std::function<void(const LoadProgress&)> on_progress;  // called serialised, after each utterance
  // Several MPI processes: each computes the features of its share of the
  // utterances (contiguous, balanced by file sizes) and all receive all.
  Processes* processes = nullptr;
};

struct UtteranceStreams {
  std::string id;
  std::string speaker;
  features::AudioFeatures audio;  // T frames
  RowMatrix visual;               // T × layout channels (mm)
  RowMatrix articulators;         // T × layout articulators (mm), from `visual`
};

struct SkippedUtterance {
  std::string id;
  std::string reason;
};

struct Dataset {
  std::vector<UtteranceStreams> utterances;  // the usable ones, in the order asked
  std::vector<SkippedUtterance> skipped;     // in the order asked
  std::vector<std::string> warnings;         // e.g. damaged cache entries (recomputed)
  std::size_t from_cache = 0;
  std::vector<std::string> ids() const;
  std::vector<std::string> speakers() const;  // distinct, in order of first appearance
  Eigen::Index frames() const;
};

// The speakers of these datasets' utterances, distinct, in order of first appearance.
std::vector<std::string> distinct_speakers(const std::vector<const Dataset*>& datasets);

// Throws avmap::Error naming `who`: when no utterance is usable, or (strict
// policy) when any is not, listing each with its reason.
Dataset load_dataset(const Corpus& corpus, const std::vector<Utterance>& utterances, const DatasetOptions& options,
                     std::string_view who);

// The check load_dataset applies to a loaded utterance's frame count: a
// reason when it is shorter than the context window needs.
std::optional<std::string> too_short(const FrontEnd& front_end, Eigen::Index frames);

// A feature-cache entry's matrices as one utterance's streams (its audio
// features, visual vector and the two durations before cutting), or the
// reason they cannot be: a missing member, shapes that disagree with each
// other, the front end, the layout or the durations, non-finite values.
// load_dataset treats any reason as a miss.
struct CachedStreams {
  features::AudioFeatures audio;
  RowMatrix visual;
  double audio_seconds = 0.0, motion_seconds = 0.0;
  double source_rate = 0.0;  // the audio's own rate; 0 in entries written before it was recorded
};
std::variant<CachedStreams, std::string> streams_from_cache_entry(std::map<std::string, RowMatrix> entry, const Corpus& corpus,
                                                                  const FrontEnd& front_end);

}  // namespace avmap::pipeline
