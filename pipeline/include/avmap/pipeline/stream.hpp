// Streaming synthesis: audio samples in, in chunks as they arrive, and each
// visual frame out as soon as it is decided (avmap stream).
//
// The front end runs frame by frame (features::FrameAnalyzer) on the samples
// resampled as they come (io::Resampler); a frame is analysed once its
// samples are in. What a frame waits for:
//   pitch     an unvoiced frame's F0 is interpolated towards the next voiced
//             frame when that comes within `pitch_lookahead` frames, else
//             held at the last voiced F0 (0 before any);
//   context   the ±offset tapped delay needs the frame `offset` ahead;
//   mapper    hmm::StreamingSynthesizer decides a frame `lag` frames later.
// The model's audio normalisation and LDA are fitted on its training set
// (no per-utterance statistics), so they apply to a stream unchanged.
// Every step computes a frame with the arithmetic offline synthesis uses on
// that frame, and frames enter each step one at a time, so the output does
// not depend on the chunking, and a lag and pitch look-ahead at least as long
// as the utterance give AvModel::predict bit for bit.
#pragma once

#include "avmap/hmm/streaming.hpp"
#include "avmap/io/audio.hpp"
#include "avmap/pipeline/av_model.hpp"

#include <memory>
#include <span>

namespace avmap::pipeline {

struct StreamOptions {
  int lag = 6;               // frames the mapper looks ahead (6 at 60 fps: 100 ms)
  int pitch_lookahead = -1;  // frames an unvoiced stretch waits for a voiced one; −1: the lag
};

// The algorithmic latency: how long after a sample arrives the frame it
// belongs to is written (not counting computation).
struct StreamLatency {
  int lag_frames = 0, pitch_frames = 0, context_frames = 0;
  double window_seconds = 0.0;  // half the analysis window and YIN's segment beyond the frame centre
  double frame_rate = 0.0;
  double seconds() const noexcept {
    return double(lag_frames + pitch_frames + context_frames) / frame_rate + window_seconds;
  }
};

class AudioStream {
 public:
  // `model` must outlive this; samples arrive at `input_rate` Hz.
  AudioStream(const AvModel& model, double input_rate, const StreamOptions& options = {});
  ~AudioStream();

  // Mono samples, full scale ±1.
  void push(std::span<const double> samples);
  // The end of the input: every remaining frame is decided. Throws when the
  // input was empty or shorter than the model's context needs.
  void finish();
  // The frames decided since the last call (frame numbers frames_taken() −
  // rows … on), as AvModel::predict gives them.
  AvModel::Prediction take();

  Eigen::Index frames_taken() const noexcept;
  StreamLatency latency() const noexcept;
  const hmm::StreamingSynthesizer& synthesizer() const noexcept;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace avmap::pipeline
