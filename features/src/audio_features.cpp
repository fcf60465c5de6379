#include "avmap/features/audio_features.hpp"

#include "avmap/features/lpc.hpp"
#include "avmap/features/transforms.hpp"
#include "avmap/features/vtln.hpp"
#include "avmap/kernels/error.hpp"

#include <numbers>

namespace avmap::features {

std::string_view to_string(FeatureSet set) noexcept {
  switch (set) {
    case FeatureSet::pp: return "pp";
    case FeatureSet::lpc: return "lpc";
    case FeatureSet::lsf: return "lsf";
    case FeatureSet::mfcc: return "mfcc";
    case FeatureSet::pcbf: return "pcbf";
    case FeatureSet::comb: return "comb";
  }
  return "comb";
}

FeatureSet parse_feature_set(std::string_view text, std::string_view who) {
  for (FeatureSet s : {FeatureSet::pp, FeatureSet::lpc, FeatureSet::lsf, FeatureSet::mfcc, FeatureSet::pcbf, FeatureSet::comb})
    if (text == to_string(s)) return s;
  fail("{}: unknown feature set '{}' (expected pp, lpc, lsf, mfcc, pcbf or comb)", who, text);
}

FrameAnalyzer::FrameAnalyzer(double sample_rate, const AudioFeatureOptions& o)
    : sample_rate_(sample_rate), options_(o), yin_(sample_rate, o.pitch),
      mfcc_(FilterbankAnalyzer::mfcc(window_length(sample_rate, o.framing), sample_rate, o.mfcc, o.warp)),
      pcbf_(FilterbankAnalyzer::critical_bands(window_length(sample_rate, o.framing), sample_rate, o.pcbf, o.warp)) {
  if (o.order < 1) fail("compute_audio_features: LPC order must be at least 1, got {}", o.order);
  const Eigen::Index length = window_length(sample_rate, o.framing);
  window_ = o.framing.hamming ? hamming_window(length) : Eigen::VectorXd::Ones(length);
  windowed_.resize(length);
  scaled_.resize(length);
  autocorrelation_.resize(std::size_t(o.order) + 1);
  frame_.lpc.resize(o.order);
  frame_.lsf.resize(o.order);
  frame_.mfcc.resize(mfcc_.outputs());
  frame_.pcbf.resize(pcbf_.outputs());
}

Eigen::Index FrameAnalyzer::begin(Eigen::Index k) const {
  const Eigen::Index centre = frame_centre(k, sample_rate_, options_.framing.frame_rate);
  return std::min(frame_start(k, sample_rate_, options_.framing) - 1, yin_.begin(centre));
}

Eigen::Index FrameAnalyzer::end(Eigen::Index k) const {
  const Eigen::Index centre = frame_centre(k, sample_rate_, options_.framing.frame_rate);
  return std::max(frame_start(k, sample_rate_, options_.framing) + window_.size(), yin_.end(centre));
}

Eigen::Index FrameAnalyzer::lookahead() const { return end(0) - frame_centre(0, sample_rate_, options_.framing.frame_rate); }

const FrameAnalyzer::Frame& FrameAnalyzer::analyze(std::span<const double> view, Eigen::Index offset, Eigen::Index k,
                                                   const double* previous_lsf) {
  const int p = options_.order;
  const Eigen::Index length = window_.size();
  frame_at(view, offset, k, sample_rate_, options_.framing, window_, windowed_.data());
  frame_.log_energy = log_energy(windowed_.data(), length);
  const Eigen::Index centre = frame_centre(k, sample_rate_, options_.framing.frame_rate);
  double aperiodicity = 1.0;
  frame_.f0 = 0.0;
  frame_.voiced = yin_.analyze(view, offset, centre, frame_.f0, aperiodicity);
  autocorrelation({windowed_.data(), std::size_t(length)}, autocorrelation_);
  levinson_durbin(autocorrelation_, {frame_.lpc.data(), std::size_t(p)});
  const std::span<double> lsf(frame_.lsf.data(), std::size_t(p));
  if (line_spectral_frequencies({frame_.lpc.data(), std::size_t(p)}, lsf)) {
    warp_line_spectral_frequencies(lsf, options_.warp);
  } else if (previous_lsf) {
    // Not minimum phase in floating point: keep the previous frame's LSFs (already warped)
    std::copy(previous_lsf, previous_lsf + p, lsf.begin());
  } else {
    // or those of A(z) = 1.
    for (int i = 0; i < p; ++i) lsf[std::size_t(i)] = (i + 1) * std::numbers::pi / (p + 1);
    warp_line_spectral_frequencies(lsf, options_.warp);
  }
  // The filterbank floors of MFCC (SPTK's 1.0) assume 16-bit sample values.
  for (Eigen::Index j = 0; j < length; ++j) scaled_(j) = 32768.0 * windowed_(j);
  mfcc_spectrum_ = &mfcc_.magnitudes(scaled_.data());
  mfcc_.from_magnitudes(*mfcc_spectrum_, frame_.mfcc.data());
  pcbf_spectrum_ = pcbf_.fft_length() == mfcc_.fft_length() ? mfcc_spectrum_ : &pcbf_.magnitudes(scaled_.data());
  pcbf_.from_magnitudes(*pcbf_spectrum_, frame_.pcbf.data());
  return frame_;
}

AudioFeatures compute_audio_features(std::span<const double> samples, double sample_rate, Eigen::Index frames,
                                     const AudioFeatureOptions& o) {
  return detail::compute_audio_features(samples, sample_rate, frames, o, nullptr, nullptr);
}

AudioFeatures detail::compute_audio_features(std::span<const double> samples, double sample_rate, Eigen::Index frames,
                                             const AudioFeatureOptions& o, RowMatrix* mfcc_spectra, RowMatrix* pcbf_spectra) {
  if (samples.empty()) fail("compute_audio_features: no samples");
  if (frames < 1) fail("compute_audio_features: at least one frame is needed, got {}", frames);
  FrameAnalyzer analyzer(sample_rate, o);
  AudioFeatures f;
  f.pp.resize(frames, 2);
  f.lpc.resize(frames, o.order);
  f.lsf.resize(frames, o.order);
  f.mfcc.resize(frames, o.mfcc.coefficients);
  f.pcbf.resize(frames, o.pcbf.bands);
  PitchTrack track;
  track.f0.resize(frames);
  track.voiced.resize(std::size_t(frames));
  for (Eigen::Index t = 0; t < frames; ++t) {
    const auto& r = analyzer.analyze(samples, 0, t, t > 0 ? f.lsf.row(t - 1).data() : nullptr);
    f.pp(t, 0) = r.log_energy;
    track.f0(t) = r.f0;
    track.voiced[std::size_t(t)] = r.voiced;
    f.lpc.row(t) = r.lpc.transpose();
    f.lsf.row(t) = r.lsf.transpose();
    f.mfcc.row(t) = r.mfcc.transpose();
    f.pcbf.row(t) = r.pcbf.transpose();
    const auto keep = [&](RowMatrix* spectra, std::span<const double> spectrum) {
      if (t == 0) spectra->resize(frames, Eigen::Index(spectrum.size()));
      std::copy(spectrum.begin(), spectrum.end(), spectra->row(t).data());
    };
    if (mfcc_spectra) keep(mfcc_spectra, analyzer.mfcc_spectrum());
    if (pcbf_spectra && analyzer.pcbf_spectrum().data() != analyzer.mfcc_spectrum().data()) keep(pcbf_spectra, analyzer.pcbf_spectrum());
  }
  f.pp.col(1) = interpolate_unvoiced(track);
  return f;
}

RowMatrix feature_matrix(const AudioFeatures& f, FeatureSet set, bool context, int offset) {
  auto maybe = [&](const RowMatrix& m) { return context ? with_context(m, offset) : m; };
  switch (set) {
    case FeatureSet::pp: return maybe(f.pp);
    case FeatureSet::lpc: return maybe(f.lpc);
    case FeatureSet::lsf: return maybe(f.lsf);
    case FeatureSet::mfcc: return maybe(f.mfcc);
    case FeatureSet::pcbf: return maybe(f.pcbf);
    case FeatureSet::comb: break;
  }
  const RowMatrix parts[] = {maybe(f.pp), maybe(f.lpc), maybe(f.lsf), maybe(f.mfcc), maybe(f.pcbf)};
  Eigen::Index columns = 0;
  for (const auto& p : parts) columns += p.cols();
  RowMatrix out(f.pp.rows(), columns);
  Eigen::Index c = 0;
  for (const auto& p : parts) out.middleCols(c, p.cols()) = p, c += p.cols();
  return out;
}

}  // namespace avmap::features
