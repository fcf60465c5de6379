// Vocal-tract-length normalisation (SPEC §1.7; Lee & Rose, IEEE Trans.
// Speech Audio Process. 1998): a voice whose vocal tract is shorter has its
// formants at higher frequencies, by about one factor α over the spectrum.
// The front end reads such a voice on the warped axis
//   φ(f) = f / α                                   for f ≤ f_c,
//   φ(f) = φ(f_c) + (f − f_c) (f_N − φ(f_c)) / (f_N − f_c)   above,
// f_N the Nyquist frequency and f_c = c · min(1, α) · f_N, c = 0.85 (the
// piecewise-linear warp of HTK's WARPFREQ with its upper cut-off, and of
// Kaldi's VtlnWarpFreq): φ is continuous and increasing and keeps f_N fixed,
// so the warped filterbank still covers the band. A voice with formants α
// times a reference's then gives, at warp α, the filterbank energies the
// reference gives at 1.
//
// What the warp applies to: the MFCC and PCBF filterbanks (their filters are
// laid on φ of each FFT bin's frequency) and the LSFs, which are themselves
// frequencies (ω ↦ π φ(ω f_N / π) / f_N: the same warp, where SPEC §1.7's
// first-order all-pass would be a second, differently shaped warp of the same
// axis). The LPC coefficients, the log energy and F0 are not warped.
#pragma once

#include "avmap/features/audio_features.hpp"

#include <span>
#include <string_view>
#include <vector>

namespace avmap::features {

inline constexpr double kWarpCutoff = 0.85;  // c: f_c over the Nyquist frequency (at α ≤ 1)
inline constexpr double kMinWarp = 0.5, kMaxWarp = 2.0;

// Throws naming `who` unless kMinWarp ≤ factor ≤ kMaxWarp.
void validate_warp(double factor, std::string_view who);

// φ(hz) for warp `factor` and Nyquist frequency `nyquist` (hz in [0, nyquist]).
double warp_frequency(double hz, double factor, double nyquist) noexcept;

// LSFs in radians (Nyquist π), warped in place; the order is kept.
void warp_line_spectral_frequencies(std::span<double> lsf, double factor) noexcept;

// The warps of a grid search: low, low + step, …, up to high (within a
// millionth of a step), each rounded to a multiple of 1e-9 so that 0.80 + 10 ×
// 0.02 is 1 exactly. Throws naming `who` on a bad range or step.
std::vector<double> warp_grid(double low, double high, double step, std::string_view who);

// A recording's features for many warps (a VTLN grid search): the front end
// runs once, at warp 1, keeping each frame's magnitude spectrum; at(α) then
// lays the warped filterbanks on those spectra and warps the LSFs, and gives
// the bits compute_audio_features gives with options.warp = α.
class WarpableAudioFeatures {
 public:
  // options.warp is ignored (the spectra do not depend on it).
  WarpableAudioFeatures(std::span<const double> samples, double sample_rate, Eigen::Index frames, const AudioFeatureOptions& options);

  Eigen::Index frames() const noexcept { return unwarped_.pp.rows(); }
  AudioFeatures at(double factor) const;

 private:
  double sample_rate_;
  AudioFeatureOptions options_;
  Eigen::Index window_;
  AudioFeatures unwarped_;
  RowMatrix mfcc_magnitudes_, pcbf_magnitudes_;  // frames × (L/2 + 1); PCBF's empty when it shares MFCC's FFT
};

}  // namespace avmap::features
