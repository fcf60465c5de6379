#include "avmap/features/vtln.hpp"

#include "avmap/features/framing.hpp"
#include "avmap/kernels/error.hpp"

#include <cmath>
#include <numbers>

namespace avmap::features {

void validate_warp(double factor, std::string_view who) {
  if (!(factor >= kMinWarp && factor <= kMaxWarp)) fail("{}: VTLN warp factor {} is outside [{}, {}]", who, factor, kMinWarp, kMaxWarp);
}

double warp_frequency(double hz, double factor, double nyquist) noexcept {
  if (factor == 1.0) return hz;
  const double cutoff = kWarpCutoff * std::min(1.0, factor) * nyquist;
  if (hz <= cutoff) return hz / factor;
  const double at_cutoff = cutoff / factor;
  return at_cutoff + (hz - cutoff) * (nyquist - at_cutoff) / (nyquist - cutoff);
}

void warp_line_spectral_frequencies(std::span<double> lsf, double factor) noexcept {
  if (factor == 1.0) return;
  for (double& w : lsf) w = warp_frequency(w, factor, std::numbers::pi);
}

std::vector<double> warp_grid(double low, double high, double step, std::string_view who) {
  validate_warp(low, who);
  validate_warp(high, who);
  if (!(high >= low)) fail("{}: the warp range [{}, {}] is empty", who, low, high);
  if (!(step > 0.0) || !std::isfinite(step)) fail("{}: the warp step must be positive, got {}", who, step);
  const double count = std::floor((high - low) / step + 1e-6);
  if (count > 10000) fail("{}: {} warps from {} to {} by {}: at most 10,000", who, count + 1, low, high, step);
  std::vector<double> grid;
  for (int i = 0; i <= int(count); ++i) grid.push_back(std::round((low + i * step) * 1e9) / 1e9);
  return grid;
}

WarpableAudioFeatures::WarpableAudioFeatures(std::span<const double> samples, double sample_rate, Eigen::Index frames,
                                             const AudioFeatureOptions& options)
    : sample_rate_(sample_rate), options_(options), window_(window_length(sample_rate, options.framing)) {
  options_.warp = 1.0;
  unwarped_ = detail::compute_audio_features(samples, sample_rate, frames, options_, &mfcc_magnitudes_, &pcbf_magnitudes_);
}

AudioFeatures WarpableAudioFeatures::at(double factor) const {
  validate_warp(factor, "VTLN");
  AudioFeatures f = unwarped_;
  if (factor == 1.0) return f;
  FilterbankAnalyzer mfcc = FilterbankAnalyzer::mfcc(window_, sample_rate_, options_.mfcc, factor);
  FilterbankAnalyzer pcbf = FilterbankAnalyzer::critical_bands(window_, sample_rate_, options_.pcbf, factor);
  const RowMatrix& pcbf_magnitudes = pcbf_magnitudes_.size() > 0 ? pcbf_magnitudes_ : mfcc_magnitudes_;
  const auto row = [](const RowMatrix& m, Eigen::Index t) { return std::span<const double>(m.row(t).data(), std::size_t(m.cols())); };
  for (Eigen::Index t = 0; t < frames(); ++t) {
    mfcc.from_magnitudes(row(mfcc_magnitudes_, t), f.mfcc.row(t).data());
    pcbf.from_magnitudes(row(pcbf_magnitudes, t), f.pcbf.row(t).data());
    warp_line_spectral_frequencies({f.lsf.row(t).data(), std::size_t(f.lsf.cols())}, factor);
  }
  return f;
}

}  // namespace avmap::features
