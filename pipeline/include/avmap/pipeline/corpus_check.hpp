// Checks of every utterance of a corpus, all at once (`avmap corpus scan`):
// what would make load_dataset skip it (unreadable audio or motion, missing
// layout channels, a duration mismatch beyond the tolerance, too short for
// the context window, NaN or missing motion beyond what can be
// interpolated) and what deserves a warning (interpolated motion samples,
// audio below the analysis rate, clipping, silence, motion slower than the
// frame rate).
#pragma once

#include "avmap/pipeline/corpus.hpp"
#include "avmap/pipeline/front_end.hpp"

#include <limits>
#include <string>
#include <vector>

namespace avmap::pipeline {

struct UtteranceCheck {
  std::string id, speaker, split;
  double audio_seconds = std::numeric_limits<double>::quiet_NaN(), audio_rate = std::numeric_limits<double>::quiet_NaN();
  double motion_seconds = std::numeric_limits<double>::quiet_NaN(), motion_rate = std::numeric_limits<double>::quiet_NaN();
  Eigen::Index frames = 0;  // at the front end's frame rate, after cutting to the shorter stream
  struct Problem {
    bool fatal = false;  // the utterance is unusable
    std::string message;
  };
  std::vector<Problem> problems;
  bool usable() const;
};

// In the order given; in parallel on `threads` threads (0: all cores).
std::vector<UtteranceCheck> check_utterances(const Corpus& corpus, const std::vector<Utterance>& utterances,
                                             const FrontEnd& front_end, double length_tolerance, int threads = 0);

}  // namespace avmap::pipeline
