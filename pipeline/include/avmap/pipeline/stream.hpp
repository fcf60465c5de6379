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
  // A normalised model's target speaker (speaker_normalization.hpp). Without its audio statistics the
  // stream normalises the audio with running estimates: the mean and variance of the frames so far,
  // started from the training speakers' average as if it had been seen for kRunningPriorFrames frames.
  TargetStatistics target;
};
inline constexpr double kRunningPriorFrames = 60.0;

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

// A whole recording through a stream, `chunk` samples at a time: what the
// stream writes, collected (AvModel::predict's when lag and look-ahead cover
// the recording).
AvModel::Prediction stream_recording(const AvModel& model, const io::Audio& audio, const StreamOptions& options = {},
                                     std::size_t chunk = 1024);

// evaluate_av_model with every utterance streamed from its recording (read
// again from the corpus: the dataset holds features, a stream takes samples).
// A normalised model streams each utterance for its speaker's entry of `targets`.
AvEvaluation evaluate_streamed(const AvModel& model, const Corpus& corpus, const Dataset& data, const StreamOptions& options,
                               bool mean_filter, int threads = 0, const TargetMap& targets = {}, Processes* processes = nullptr);

}  // namespace avmap::pipeline
