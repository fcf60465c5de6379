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

// YIN of one frame, prepared once (lag range, buffers): yin_pitch's frames.
class YinAnalyzer {
 public:
  YinAnalyzer(double sample_rate, const PitchOptions& options);
  // The samples [begin, end) a frame centred on `centre` reads.
  Eigen::Index begin(Eigen::Index centre) const noexcept { return centre - (window_ + tau_max_) / 2; }
  Eigen::Index end(Eigen::Index centre) const noexcept { return begin(centre) + Eigen::Index(segment_.size()); }
  // The frame centred on sample `centre` of a signal of which `view` holds
  // samples [offset, offset + view.size()), zero elsewhere: true and its F0
  // (Hz) and d' at the period when voiced.
  bool analyze(std::span<const double> view, Eigen::Index offset, Eigen::Index centre, double& f0, double& aperiodicity);

 private:
  double sample_rate_;
  PitchOptions options_;
  Eigen::Index tau_min_, tau_max_, window_;
  std::vector<double> segment_, d_, dn_;
};

// log(Σ x_n² + 1e-10) of one windowed frame, summed in order (PP's energy).
double log_energy(const double* frame, Eigen::Index length) noexcept;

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
