// Filterbank features of windowed frames (SPEC §2.1): mel-frequency cepstral
// coefficients and perceptual critical-band log energies.
//
// MFCC follows HTK (HTK Book §5.4) as SPTK's `mfcc` does: magnitude spectrum
// |X(k)|, k = 1…L/2 − 1, of the zero-padded L-point FFT; n triangular filters
// with centres equally spaced on the mel scale m(f) = 1127.01048 ln(1 + f/700)
// at c·m(fs/2)/(n+1), c = 1…n; log energies floored at `floor`; DCT-II
// c_i = √(2/n) Σ_j e_j cos(π i (j − ½)/n), i = 1…p; liftering
// c_i ← (1 + (Q/2) sin(π i/Q)) c_i.
// PCBF: log energies of triangular filters equally spaced on the Bark scale
// z(f) = 13 atan(0.00076 f) + 3.5 atan((f/7500)²) (Zwicker & Terhardt 1980),
// from the power spectrum.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <unsupported/Eigen/FFT>

#include <complex>
#include <span>
#include <vector>

namespace avmap::features {

// Smallest power of two strictly above `length` (SPTK's default FFT length).
Eigen::Index fft_length_for(Eigen::Index length);

struct MfccOptions {
  int coefficients = 12;  // c1…c12
  int channels = 20;
  int lifter = 22;        // Q; 0 disables
  double floor = 1.0;     // of the filterbank energies before the log (SPTK -e)
  Eigen::Index fft_length = 0;  // 0: fft_length_for(window)
  bool operator==(const MfccOptions&) const = default;
};

// frames: windowed (and pre-emphasised) frames; sample_rate in Hz.
RowMatrix mfcc(ConstRowMatrixRef frames, double sample_rate, const MfccOptions& options = {});

struct CriticalBandOptions {
  int bands = 12;
  double floor = 1e-10;  // of the band energies before the log
  Eigen::Index fft_length = 0;  // 0: fft_length_for(window)
  bool operator==(const CriticalBandOptions&) const = default;
};

RowMatrix critical_band_energies(ConstRowMatrixRef frames, double sample_rate, const CriticalBandOptions& options = {});

// The analysis of one windowed frame, prepared once for a window length: the
// zero-padded FFT, the triangular filters as their runs of non-zero weights,
// the floor and log and, for MFCC, the liftered DCT. Every sum runs in a
// fixed order over one frame, so a frame gets the same bits alone (a stream)
// as among the rows of a recording: mfcc() and critical_band_energies() run
// it row by row.
class FilterbankAnalyzer {
 public:
  // warp: the VTLN factor α of the frequency axis the filters are laid on (vtln.hpp; 1: none).
  static FilterbankAnalyzer mfcc(Eigen::Index window, double sample_rate, const MfccOptions& options, double warp = 1.0);
  static FilterbankAnalyzer critical_bands(Eigen::Index window, double sample_rate, const CriticalBandOptions& options,
                                           double warp = 1.0);

  Eigen::Index window() const noexcept { return window_; }
  int outputs() const noexcept { return outputs_; }
  Eigen::Index fft_length() const noexcept { return fft_length_; }
  // frame: window() samples; out: outputs() values.
  void analyze(const double* frame, double* out);
  // The two halves of analyze: |X(k)|, k = 0…L/2, of a frame, and the
  // outputs from such a spectrum (of another analyzer with the same FFT
  // length: MFCC and PCBF share one FFT).
  const std::vector<double>& magnitudes(const double* frame);
  void from_magnitudes(std::span<const double> magnitudes, double* out);

 private:
  struct Filter {
    Eigen::Index first_bin = 0;
    std::vector<double> weights;
  };
  FilterbankAnalyzer(Eigen::Index window, Eigen::Index fft_length, double sample_rate, int channels, bool mel, double floor,
                     double warp);

  Eigen::Index window_ = 0, fft_length_ = 0;
  int outputs_ = 0;
  bool power_ = false;  // filters on |X|² (PCBF), else on |X| (MFCC)
  double floor_ = 1.0;
  std::vector<Filter> filters_;
  RowMatrix dct_;  // channels × coefficients (MFCC), empty for PCBF
  Eigen::FFT<double> fft_;
  std::vector<double> input_, magnitudes_, spectrum_, energies_;
  std::vector<std::complex<double>> output_;
};

}  // namespace avmap::features
