#include "avmap/features/audio_features.hpp"

#include "avmap/features/lpc.hpp"
#include "avmap/features/transforms.hpp"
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

AudioFeatures compute_audio_features(std::span<const double> samples, double sample_rate, Eigen::Index frames,
                                     const AudioFeatureOptions& o) {
  if (samples.empty()) fail("compute_audio_features: no samples");
  AudioFeatures f;
  const RowMatrix windowed = frame_signal(samples, sample_rate, frames, o.framing);
  f.pp = prosodic_features(windowed, samples, sample_rate, o.framing.frame_rate, o.pitch);
  f.lpc.resize(frames, o.order);
  Eigen::VectorXd gain(frames);
  linear_prediction(windowed, o.order, f.lpc, gain);
  f.lsf.resize(frames, o.order);
  for (Eigen::Index t = 0; t < frames; ++t) {
    if (!line_spectral_frequencies({f.lpc.row(t).data(), std::size_t(o.order)}, {f.lsf.row(t).data(), std::size_t(o.order)})) {
      // Not minimum phase in floating point: keep the previous frame's LSFs
      // (or those of A(z) = 1).
      for (int i = 0; i < o.order; ++i)
        f.lsf(t, i) = t > 0 ? f.lsf(t - 1, i) : (i + 1) * std::numbers::pi / (o.order + 1);
    }
  }
  // The filterbank floors of MFCC (SPTK's 1.0) assume 16-bit sample values.
  const RowMatrix scaled = 32768.0 * windowed;
  f.mfcc = mfcc(scaled, sample_rate, o.mfcc);
  f.pcbf = critical_band_energies(scaled, sample_rate, o.pcbf);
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
