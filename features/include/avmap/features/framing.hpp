// Short-time analysis frames at the video rate: one audio frame per visual
// frame (SPEC §2.1). Frame k is centred on the sample nearest to time
// k / frame_rate; it spans window_hops hops, is pre-emphasised
// (x[n] − α x[n−1]) and Hamming-windowed; samples outside the signal are 0.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <span>

namespace avmap::features {

struct FrameOptions {
  double frame_rate = 60.0;   // frames per second (the visual rate)
  double window_hops = 2.5;   // window length in hops (SPEC: ~2–3)
  double preemphasis = 0.97;  // α; 0 disables
  bool hamming = true;        // false: rectangular window
  bool operator==(const FrameOptions&) const = default;
};

// Samples per window for a given sample rate (even number ≥ 2).
Eigen::Index window_length(double sample_rate, const FrameOptions& options);

// Frames that cover `samples`: round(duration · frame_rate), at least 1.
Eigen::Index frame_count(std::size_t samples, double sample_rate, double frame_rate);

// frames × window_length, row k = frame k.
RowMatrix frame_signal(std::span<const double> samples, double sample_rate, Eigen::Index frames,
                       const FrameOptions& options);

// The sample frame k is centred on: round(k · sample_rate / frame_rate).
Eigen::Index frame_centre(Eigen::Index k, double sample_rate, double frame_rate);

// The first sample frame k's window covers (pre-emphasis reads one before it).
Eigen::Index frame_start(Eigen::Index k, double sample_rate, const FrameOptions& options);

// Frame k, windowed, into out (window_length samples) from `view`, samples
// [offset, offset + view.size()) of a signal that is zero elsewhere; `window`
// is the options' window (hamming_window or ones). frame_signal's rows.
void frame_at(std::span<const double> view, Eigen::Index offset, Eigen::Index k, double sample_rate, const FrameOptions& options,
              const Eigen::VectorXd& window, double* out);

// w[n] = 0.54 − 0.46 cos(2πn/(N−1)), n = 0…N−1 (SPTK's and numpy's Hamming).
Eigen::VectorXd hamming_window(Eigen::Index length);

}  // namespace avmap::features
