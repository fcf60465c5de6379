// The audio front end of a model: the analysis sample rate and every setting
// that shapes the audio features (framing, window, pre-emphasis, LPC order,
// MFCC and critical-band filterbanks, pitch range, context offset). One
// value of it is fitted into every bundle, keys every feature-cache entry and
// rebuilds the features at synthesis, so training and synthesis cannot
// disagree (SPEC §2.1).
#pragma once

#include "avmap/features/audio_features.hpp"
#include "avmap/features/vtln.hpp"
#include "avmap/io/audio.hpp"

#include <nlohmann/json.hpp>

#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

struct FrontEnd {
  double sample_rate = 16000.0;          // analysis rate (Hz); audio is resampled to it
  features::AudioFeatureOptions audio;  // audio.framing.frame_rate is the visual rate
  bool operator==(const FrontEnd&) const = default;
};

// Throws avmap::Error naming `who` and the setting on a value the front end
// cannot use (non-positive rates, an LPC order the window cannot carry, more
// cepstra than filterbank channels, …).
void validate(const FrontEnd& front_end, std::string_view who);

// Every field, by name; the inverse requires every field (a missing or
// mistyped one throws naming `where`), except "warp", the VTLN factor of an
// adapted bundle's front end (adaptation.hpp), written only when it is not 1:
// the settings of every unwarped front end, and so the feature-cache keys
// and bundles, are those of before VTLN.
nlohmann::json to_json(const FrontEnd& front_end);
FrontEnd front_end_from_json(const nlohmann::json& json, std::string_view where);

// The per-frame features of a recording: resampled to the analysis rate, cut
// into round(duration · frame rate) frames. Throws naming `where` when the
// audio is empty.
features::AudioFeatures extract_audio_features(const FrontEnd& front_end, const io::Audio& audio, std::string_view where);
// The same, for any VTLN warp (features/vtln.hpp; front_end.audio.warp is ignored).
features::WarpableAudioFeatures warpable_audio_features(const FrontEnd& front_end, const io::Audio& audio, std::string_view where);

// Frames of a recording of `seconds` at the front end's frame rate.
Eigen::Index frame_count(const FrontEnd& front_end, double seconds);

// Audio sampled below the analysis rate: one policy in every command (synth,
// stream, render, eval, train, sweep, features, corpus scan). It is
// upsampled and used, with one warning naming the source: it holds nothing
// above half its own rate, so the upper bands of the spectral features are
// empty and the predictions are poorer than on audio at the analysis rate.
// The warning's text for `source` at `rate` Hz; empty at or above the
// analysis rate (or for an unknown rate, 0).
std::string low_rate_warning(const FrontEnd& front_end, double rate, std::string_view source);

// The feature-set names a model can be trained on: the five of features/
// and COMB (audio_features.hpp), plus "lda", the LDA of COMB (SPEC §2.1).
const std::vector<std::string>& feature_set_names();
// Throws naming `who` and listing the valid names when `name` is not one.
void check_feature_set_name(std::string_view name, std::string_view who);
// Dimensions of a feature set's vectors under this front end.
int feature_dims(const FrontEnd& front_end, std::string_view name, bool context, int lda_dims);

}  // namespace avmap::pipeline
