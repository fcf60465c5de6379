#include "avmap/features/spectral.hpp"

#include "avmap/kernels/error.hpp"

#include <unsupported/Eigen/FFT>

#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

namespace avmap::features {
namespace {

double mel(double hz) { return 1127.01048 * std::log(1.0 + hz / 700.0); }
double bark(double hz) { return 13.0 * std::atan(0.00076 * hz) + 3.5 * std::atan(std::pow(hz / 7500.0, 2)); }

// Weights of `channels` triangular filters with centres equally spaced in
// warp(f) at c·warp(fs/2)/(channels+1), c = 1…channels, over FFT bins
// first_bin…L/2 − 1 of frequency k·fs/L: (L/2 + 1) × channels.
template <class Warp>
Eigen::MatrixXd triangular_filters(Eigen::Index fft_length, double sample_rate, int channels, Eigen::Index first_bin,
                                   Warp warp) {
  const Eigen::Index bins = fft_length / 2 + 1;
  const double top = warp(sample_rate / 2.0);
  const double spacing = top / (channels + 1);
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(bins, channels);
  for (Eigen::Index k = first_bin; k < fft_length / 2; ++k) {
    const double position = warp(double(k) * sample_rate / double(fft_length)) / spacing;  // in channel units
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

RowMatrix magnitude_spectrum(ConstRowMatrixRef frames, Eigen::Index fft_length) {
  if (fft_length < frames.cols()) fail("magnitude_spectrum: FFT length {} below the frame length {}", fft_length, frames.cols());
  Eigen::FFT<double> fft;
  std::vector<double> input(std::size_t(fft_length), 0.0);
  std::vector<std::complex<double>> output;
  RowMatrix out(frames.rows(), fft_length / 2 + 1);
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    std::copy(frames.row(t).data(), frames.row(t).data() + frames.cols(), input.begin());
    fft.fwd(output, input);
    for (Eigen::Index k = 0; k <= fft_length / 2; ++k) out(t, k) = std::abs(output[std::size_t(k)]);
  }
  return out;
}

RowMatrix mfcc(ConstRowMatrixRef frames, double sample_rate, const MfccOptions& o) {
  if (o.coefficients < 1 || o.channels < 1 || o.coefficients >= o.channels)
    fail("mfcc: need 1 ≤ coefficients < channels, got {} and {}", o.coefficients, o.channels);
  const Eigen::Index length = o.fft_length > 0 ? o.fft_length : fft_length_for(frames.cols());
  const RowMatrix spectrum = magnitude_spectrum(frames, length);
  const Eigen::MatrixXd filters = triangular_filters(length, sample_rate, o.channels, 1, mel);
  RowMatrix energies = spectrum * filters;
  energies = energies.cwiseMax(o.floor).array().log().matrix();
  // DCT-II (HTK): c_i = √(2/n) Σ_j e_j cos(π i (j − ½)/n), j = 1…n.
  Eigen::MatrixXd dct(o.channels, o.coefficients);
  for (int j = 0; j < o.channels; ++j)
    for (int i = 1; i <= o.coefficients; ++i) {
      const double lift = o.lifter > 0 ? 1.0 + 0.5 * o.lifter * std::sin(std::numbers::pi * i / o.lifter) : 1.0;
      dct(j, i - 1) = lift * std::sqrt(2.0 / o.channels) * std::cos(std::numbers::pi * i * (j + 0.5) / o.channels);
    }
  return energies * dct;
}

RowMatrix critical_band_energies(ConstRowMatrixRef frames, double sample_rate, const CriticalBandOptions& o) {
  if (o.bands < 1) fail("critical_band_energies: need at least one band, got {}", o.bands);
  const Eigen::Index length = o.fft_length > 0 ? o.fft_length : fft_length_for(frames.cols());
  const RowMatrix power = magnitude_spectrum(frames, length).array().square().matrix();
  const Eigen::MatrixXd filters = triangular_filters(length, sample_rate, o.bands, 1, bark);
  return (power * filters).cwiseMax(o.floor).array().log().matrix();
}

}  // namespace avmap::features
