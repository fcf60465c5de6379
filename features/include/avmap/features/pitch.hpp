// Prosodic features (PP, SPEC §2.1): log energy and F0 per frame.
//
// F0 by YIN (de Cheveigné & Kawahara 2002, JASA 111(4)): difference function
// d(τ) = Σ_{j<W} (x_j − x_{j+τ})², cumulative-mean-normalised
// d'(τ) = d(τ) τ / Σ_{k≤τ} d(k); the first local minimum of d' below the
// threshold within [fs/max_f0, fs/min_f0], refined by parabolic
// interpolation, gives the period (steps 2–5 of the paper). A frame with no
// such minimum is unvoiced.
#pragma once

#include "avmap/features/framing.hpp"
#include "avmap/kernels/linalg.hpp"

#include <span>
#include <vector>

namespace avmap::features {

struct PitchOptions {
  double min_f0 = 60.0;    // Hz
  double max_f0 = 400.0;   // Hz
  double threshold = 0.25; // on d'(τ); chosen against SPTK on real speech (tests)
  bool operator==(const PitchOptions&) const = default;
};

struct PitchTrack {
  Eigen::VectorXd f0;           // Hz; 0 where unvoiced
  std::vector<bool> voiced;
  Eigen::VectorXd aperiodicity; // d'(τ) at the chosen period (1 where undefined)
};

// YIN at the given analysis centres (sample indices). Samples outside the
// signal are zero.
PitchTrack yin_pitch(std::span<const double> samples, double sample_rate, std::span<const Eigen::Index> centres,
                     const PitchOptions& options = {});

// The sample index frame k is centred on (as frame_signal).
std::vector<Eigen::Index> frame_centres(Eigen::Index frames, double sample_rate, double frame_rate);

// F0 with unvoiced stretches filled by linear interpolation between the
// neighbouring voiced frames (held constant at the ends; 0 if none is voiced).
Eigen::VectorXd interpolate_unvoiced(const PitchTrack& track);

// PP: frames × 2, [log(Σ w_n² x_n² + 1e-10) of each windowed frame (the
// rows of `windowed`, as frame_signal makes them), F0 in Hz at the frame
// centres with unvoiced frames interpolated].
RowMatrix prosodic_features(ConstRowMatrixRef windowed, std::span<const double> samples, double sample_rate,
                            double frame_rate, const PitchOptions& pitch = {});

}  // namespace avmap::features
