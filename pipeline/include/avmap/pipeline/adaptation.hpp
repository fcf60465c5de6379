// Adapting a bundle to a voice it has never heard, from that voice's audio
// alone (av_model.hpp's AudioAdaptation): the mapper's audio input vectors of
// the target's recordings (the first `seconds` of them), and the
// constrained-MLLR transform that maximises their likelihood under the
// mapper's audio HMM (hmm/cmllr.hpp), the MAP means (hmm/map_adaptation.hpp),
// both, or the MLLR means (hmm/mllr.hpp), each optionally after VTLN (features/vtln.hpp): the warp
// factor α on a grid that maximises the unadapted audio HMM's likelihood of the warped input, the
// method then estimated on the input at α. Nothing of the target's motion is read.
//
// VTLN's choice ignores the Jacobian of the warp (as Lee & Rose and HTK do): the features are not an
// invertible map of one another across α, and the grid compares their likelihoods as they are.
#pragma once

#include "avmap/pipeline/av_model.hpp"

#include <string>
#include <vector>

namespace avmap::pipeline {

struct AdaptationOptions {
  AdaptationMethod method = AdaptationMethod::cmllr;  // none only with vtln
  bool vtln = false;
  double warp_low = 0.80, warp_high = 1.20, warp_step = 0.02;  // VTLN's grid (SPEC §1.7)
  hmm::TransformForm form = hmm::TransformForm::diagonal;  // CMLLR's (diagonal: results/adaptation/)
  double prior_weight = 10.0;                          // MAP's τ (frames)
  int classes = 1;           // CMLLR's regression classes (hmm/cmllr.hpp; cmllr and vtln+cmllr only)
  double class_frames = 0.0;  // a class's own transform needs this much occupancy (0: 4× its free parameters)
  double seconds = 0.0;  // use at most this much audio (the recordings in order, the last one cut); 0: all of it
  int max_iterations = 20;
  double tolerance = 1e-6;
  int threads = 0;
};
// Throws naming `who` on a negative or non-finite `seconds` or bad EM settings.
void validate(const AdaptationOptions& options, std::string_view who);

// The block form's blocks: the mapper's audio input by feature stream (COMB: PP, LPC, LSF, MFCC and
// PCBF, each with its context; any other feature set, LDA included, is one stream).
std::vector<int> audio_streams(const AvModel& model);

// The adaptation of `model` (its own adaptation, if any, is ignored: estimated from the unadapted
// input and mapper) to the speaker of these recordings' audio features; `source` says what they are.
// `target`: a speaker-normalised model's audio statistics of the speaker, as predict uses them (not with VTLN:
// they are statistics of unwarped features).
// Features at one warp serve every method but VTLN (refused); VTLN needs them at every warp.
AudioAdaptation estimate_adaptation(const AvModel& model, const std::vector<const features::AudioFeatures*>& audio,
                                    const AdaptationOptions& options, std::string source, const TargetStatistics& target = {});
AudioAdaptation estimate_adaptation(const AvModel& model, const std::vector<const features::WarpableAudioFeatures*>& audio,
                                    const AdaptationOptions& options, std::string source, const TargetStatistics& target = {});

// The audio features of recordings (for any warp), read in order until `seconds` of audio are there
// (0: all), each resampled to the model's rate; a recording that cannot be read or is too short for
// the context fails naming it. `warnings` receives the low-rate warnings.
std::vector<features::WarpableAudioFeatures> adaptation_audio(const AvModel& model, const std::vector<Recording>& recordings,
                                                              double seconds, std::vector<std::string>* warnings = nullptr);

// The two steps above for `avmap adapt`, `eval --adapt-split` and Python: the recordings' audio (at most
// options.seconds of it), then the adaptation, its source "<what>, N recordings, S s". Give the result
// to AvModel::adapt, which also sets the front end's warp.
AudioAdaptation adapt_to_recordings(const AvModel& model, const std::vector<Recording>& recordings, const AdaptationOptions& options,
                                    std::string_view what, const TargetStatistics& target = {},
                                    std::vector<std::string>* warnings = nullptr);

}  // namespace avmap::pipeline
