#include "avmap/features/spectral.hpp"

#include "avmap/features/vtln.hpp"

#include "avmap/kernels/error.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

namespace avmap::features {
namespace {

double mel(double hz) { return 1127.01048 * std::log(1.0 + hz / 700.0); }
double bark(double hz) { return 13.0 * std::atan(0.00076 * hz) + 3.5 * std::atan(std::pow(hz / 7500.0, 2)); }

// Weights of `channels` triangular filters with centres equally spaced in
// scale(f) at c·scale(fs/2)/(channels+1), c = 1…channels, over FFT bins
// first_bin…L/2 − 1 of frequency k·fs/L read at φ(k·fs/L), φ the VTLN warp
// by `warp` (vtln.hpp): (L/2 + 1) × channels.
template <class Scale>
Eigen::MatrixXd triangular_filters(Eigen::Index fft_length, double sample_rate, int channels, Eigen::Index first_bin,
                                   Scale scale, double warp) {
  const Eigen::Index bins = fft_length / 2 + 1;
  const double nyquist = sample_rate / 2.0;
  const double top = scale(nyquist);
  const double spacing = top / (channels + 1);
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(bins, channels);
  for (Eigen::Index k = first_bin; k < fft_length / 2; ++k) {
    const double hz = double(k) * sample_rate / double(fft_length);
    const double position = scale(warp_frequency(hz, warp, nyquist)) / spacing;  // in channel units
    for (int c = 1; c <= channels; ++c) {
      const double distance = std::abs(position - c);
      if (distance < 1.0) w(k, c - 1) = 1.0 - distance;
    }
  }
  return w;
}

}  // namespace

Eigen::Index fft_length_for(Eigen::Index length) {
  Eigen::Index n = 1;
  while (n <= length) n *= 2;
  return n;
}

FilterbankAnalyzer::FilterbankAnalyzer(Eigen::Index window, Eigen::Index fft_length, double sample_rate, int channels, bool mel_scale,
                                       double floor, double warp)
    : window_(window), fft_length_(fft_length), outputs_(channels), power_(!mel_scale), floor_(floor) {
  if (fft_length_ < window_) fail("FilterbankAnalyzer: FFT length {} below the frame length {}", fft_length_, window_);
  validate_warp(warp, "FilterbankAnalyzer");
  const Eigen::MatrixXd w = mel_scale ? triangular_filters(fft_length_, sample_rate, channels, 1, mel, warp)
                                      : triangular_filters(fft_length_, sample_rate, channels, 1, bark, warp);
  filters_.resize(std::size_t(channels));
  for (int c = 0; c < channels; ++c) {
    Eigen::Index first = 0, last = w.rows();
    while (first < last && w(first, c) == 0.0) ++first;
    while (last > first && w(last - 1, c) == 0.0) --last;
    filters_[std::size_t(c)].first_bin = first;
    filters_[std::size_t(c)].weights.assign(w.col(c).data() + first, w.col(c).data() + last);
  }
  input_.assign(std::size_t(fft_length_), 0.0);
  spectrum_.resize(std::size_t(fft_length_ / 2 + 1));
  magnitudes_.resize(spectrum_.size());
  energies_.resize(std::size_t(channels));
}

FilterbankAnalyzer FilterbankAnalyzer::mfcc(Eigen::Index window, double sample_rate, const MfccOptions& o, double warp) {
  if (o.coefficients < 1 || o.channels < 1 || o.coefficients >= o.channels)
    fail("mfcc: need 1 ≤ coefficients < channels, got {} and {}", o.coefficients, o.channels);
  FilterbankAnalyzer a(window, o.fft_length > 0 ? o.fft_length : fft_length_for(window), sample_rate, o.channels, true, o.floor, warp);
  // DCT-II (HTK): c_i = √(2/n) Σ_j e_j cos(π i (j − ½)/n), j = 1…n.
  a.dct_.resize(o.channels, o.coefficients);
  for (int j = 0; j < o.channels; ++j)
    for (int i = 1; i <= o.coefficients; ++i) {
      const double lift = o.lifter > 0 ? 1.0 + 0.5 * o.lifter * std::sin(std::numbers::pi * i / o.lifter) : 1.0;
      a.dct_(j, i - 1) = lift * std::sqrt(2.0 / o.channels) * std::cos(std::numbers::pi * i * (j + 0.5) / o.channels);
    }
  a.outputs_ = o.coefficients;
  return a;
}

FilterbankAnalyzer FilterbankAnalyzer::critical_bands(Eigen::Index window, double sample_rate, const CriticalBandOptions& o,
                                                      double warp) {
  if (o.bands < 1) fail("critical_band_energies: need at least one band, got {}", o.bands);
  return FilterbankAnalyzer(window, o.fft_length > 0 ? o.fft_length : fft_length_for(window), sample_rate, o.bands, false, o.floor, warp);
}

void FilterbankAnalyzer::analyze(const double* frame, double* out) { from_magnitudes(magnitudes(frame), out); }

const std::vector<double>& FilterbankAnalyzer::magnitudes(const double* frame) {
  std::copy(frame, frame + window_, input_.begin());
  fft_.fwd(output_, input_);
  for (std::size_t k = 0; k < magnitudes_.size(); ++k) magnitudes_[k] = std::sqrt(std::norm(output_[k]));
  return magnitudes_;
}

void FilterbankAnalyzer::from_magnitudes(std::span<const double> magnitudes, double* out) {
  if (magnitudes.size() != spectrum_.size()) fail("FilterbankAnalyzer: {} magnitudes, expected {}", magnitudes.size(), spectrum_.size());
  for (std::size_t k = 0; k < spectrum_.size(); ++k) spectrum_[k] = power_ ? magnitudes[k] * magnitudes[k] : magnitudes[k];
  for (std::size_t c = 0; c < filters_.size(); ++c) {
    const Filter& f = filters_[c];
    double e = 0.0;
    for (std::size_t i = 0; i < f.weights.size(); ++i) e += f.weights[i] * spectrum_[std::size_t(f.first_bin) + i];
    energies_[c] = std::log(std::max(e, floor_));
  }
  if (dct_.size() == 0) {
    std::copy(energies_.begin(), energies_.end(), out);
    return;
  }
  for (Eigen::Index i = 0; i < dct_.cols(); ++i) {
    double c = 0.0;
    for (Eigen::Index j = 0; j < dct_.rows(); ++j) c += energies_[std::size_t(j)] * dct_(j, i);
    out[i] = c;
  }
}

namespace {
RowMatrix analyze_rows(FilterbankAnalyzer analyzer, ConstRowMatrixRef frames) {
  RowMatrix out(frames.rows(), analyzer.outputs());
  for (Eigen::Index t = 0; t < frames.rows(); ++t) analyzer.analyze(frames.row(t).data(), out.row(t).data());
  return out;
}
}  // namespace

RowMatrix mfcc(ConstRowMatrixRef frames, double sample_rate, const MfccOptions& o) {
  return analyze_rows(FilterbankAnalyzer::mfcc(frames.cols(), sample_rate, o), frames);
}

RowMatrix critical_band_energies(ConstRowMatrixRef frames, double sample_rate, const CriticalBandOptions& o) {
  return analyze_rows(FilterbankAnalyzer::critical_bands(frames.cols(), sample_rate, o), frames);
}

}  // namespace avmap::features
