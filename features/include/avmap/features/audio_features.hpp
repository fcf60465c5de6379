// The paper's audio feature sets (Fu et al. 2005 §IV-A, §V-C; SPEC §2.1),
// one frame per visual frame: PP (log energy, F0), LPC (12), LSF (12),
// MFCC (12), PCBF (12), each optionally with the ±5-frame context, and COMB,
// the concatenation of all five with context (6 + 4·36 = 150 dims).
#pragma once

#include "avmap/features/framing.hpp"
#include "avmap/features/pitch.hpp"
#include "avmap/features/spectral.hpp"
#include "avmap/kernels/linalg.hpp"

#include <span>
#include <string_view>

namespace avmap::features {

enum class FeatureSet { pp, lpc, lsf, mfcc, pcbf, comb };
std::string_view to_string(FeatureSet set) noexcept;
FeatureSet parse_feature_set(std::string_view text, std::string_view who);  // "pp", "lpc", …, "comb"

struct AudioFeatureOptions {
  FrameOptions framing;
  int order = 12;  // LPC/LSF order
  MfccOptions mfcc;
  CriticalBandOptions pcbf;
  PitchOptions pitch;
  int context = 5;  // tapped-delay offset in frames
  double warp = 1.0;  // VTLN factor α of the filterbanks and LSFs (vtln.hpp; 1: none)
  bool operator==(const AudioFeatureOptions&) const = default;
};

// Per-frame features of one utterance, without context.
struct AudioFeatures {
  RowMatrix pp, lpc, lsf, mfcc, pcbf;
};

// The front end one frame at a time, prepared once (window, filterbanks, DCT,
// FFT, YIN buffers): compute_audio_features runs it on every frame, and a
// stream (pipeline/stream.hpp) on each frame as its samples arrive, with the
// same arithmetic, so both give the same bits.
class FrameAnalyzer {
 public:
  FrameAnalyzer(double sample_rate, const AudioFeatureOptions& options);

  // The samples [begin, end) frame k reads: its window, the sample before
  // it (pre-emphasis) and its YIN segment.
  Eigen::Index begin(Eigen::Index k) const;
  Eigen::Index end(Eigen::Index k) const;
  // Samples a frame reads beyond its centre (the same for every frame): how
  // long after a frame's time its last sample arrives.
  Eigen::Index lookahead() const;

  struct Frame {
    double log_energy = 0.0;
    double f0 = 0.0;  // Hz, 0 where unvoiced (before interpolate_unvoiced)
    bool voiced = false;
    Eigen::VectorXd lpc, lsf, mfcc, pcbf;
  };
  // Frame k of a signal of which `view` holds samples [offset, offset +
  // view.size()), zero elsewhere. previous_lsf: frame k − 1's LSFs (the
  // fallback where A(z) is not minimum phase in floating point), nullptr for
  // frame 0.
  const Frame& analyze(std::span<const double> view, Eigen::Index offset, Eigen::Index k, const double* previous_lsf);
  // The last analysed frame's magnitude spectra |X(k)|, k = 0…L/2, that MFCC and PCBF were computed
  // from (the same one when they share an FFT length).
  std::span<const double> mfcc_spectrum() const noexcept { return *mfcc_spectrum_; }
  std::span<const double> pcbf_spectrum() const noexcept { return *pcbf_spectrum_; }

 private:
  double sample_rate_;
  AudioFeatureOptions options_;
  Eigen::VectorXd window_, windowed_, scaled_;
  YinAnalyzer yin_;
  FilterbankAnalyzer mfcc_, pcbf_;
  std::vector<double> autocorrelation_;
  const std::vector<double>*mfcc_spectrum_ = nullptr, *pcbf_spectrum_ = nullptr;
  Frame frame_;
};

// samples at sample_rate (Hz), full scale ±1; `frames` analysis frames at
// framing.frame_rate.
AudioFeatures compute_audio_features(std::span<const double> samples, double sample_rate, Eigen::Index frames,
                                     const AudioFeatureOptions& options = {});
namespace detail {
// The same, also keeping every frame's spectra (frames × (L/2 + 1)); pcbf_spectra stays empty where
// PCBF shares MFCC's FFT (vtln.hpp's WarpableAudioFeatures).
AudioFeatures compute_audio_features(std::span<const double> samples, double sample_rate, Eigen::Index frames,
                                     const AudioFeatureOptions& options, RowMatrix* mfcc_spectra, RowMatrix* pcbf_spectra);
}  // namespace detail

// One feature set, with the ±offset tapped-delay context (eq. 9) or
// without; COMB is the concatenation of the five (150 dims with context, 50
// without).
RowMatrix feature_matrix(const AudioFeatures& features, FeatureSet set, bool context, int offset = 5);

}  // namespace avmap::features
