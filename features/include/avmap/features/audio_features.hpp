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
  bool operator==(const AudioFeatureOptions&) const = default;
};

// Per-frame features of one utterance, without context.
struct AudioFeatures {
  RowMatrix pp, lpc, lsf, mfcc, pcbf;
};

// samples at sample_rate (Hz), full scale ±1; `frames` analysis frames at
// framing.frame_rate.
AudioFeatures compute_audio_features(std::span<const double> samples, double sample_rate, Eigen::Index frames,
                                     const AudioFeatureOptions& options = {});

// One feature set, with the ±offset tapped-delay context (eq. 9) or
// without; COMB is the concatenation of the five (150 dims with context, 50
// without).
RowMatrix feature_matrix(const AudioFeatures& features, FeatureSet set, bool context, int offset = 5);

}  // namespace avmap::features
