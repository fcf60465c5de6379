// Speaker-adaptive training (SPEC §1.7; Anastasakos, McDonough, Schwartz & Makhoul, ICSLP 1996): pooled
// training over several speakers in which each training speaker s has its own constrained-MLLR
// transform W_s of the mapper's audio input (hmm/cmllr.hpp). Rounds alternate
//   1. W_s maximising the likelihood of speaker s's input under the current mapper's audio HMM
//      (from the identity, by the same EM as `avmap adapt`), for every s;
//   2. the mapper trained further on the input with each speaker's transform applied (Baum-Welch from
//      its current parameters, hmm::retrain_mapper; R-HMM's audio HMM remapped from its visual HMM);
//      the visual side is not transformed.
// The result is a canonical mapper: the speakers' differences that an affine map of the audio input
// explains are in the W_s, not in its states. A new voice is then adapted to it as to any bundle (CMLLR
// of the target's audio, adaptation.hpp); the W_s themselves describe the training speakers only, and
// the bundle records how each round went, not the transforms.
#pragma once

#include "avmap/hmm/cmllr.hpp"
#include "avmap/hmm/cross_modal.hpp"
#include "avmap/kernels/linalg.hpp"

#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

struct SatOptions {
  int rounds = 0;  // 0: no speaker-adaptive training
  hmm::TransformForm form = hmm::TransformForm::diagonal;
  int max_iterations = 20;  // each transform's EM
  double tolerance = 1e-6;
  bool operator==(const SatOptions&) const = default;
};
// Throws naming `who` on a negative round count or bad EM settings.
void validate(const SatOptions& options, std::string_view who);
// validate, and with rounds, at least two distinct speakers among the training sequences' `speakers`.
void check_sat(const SatOptions& options, const std::vector<std::string>& speakers);

// One training speaker in the last round: its transform's log-likelihood per frame under that round's
// mapper, at the identity and at W_s.
struct SatSpeaker {
  std::string speaker;
  long frames = 0;
  double log_likelihood_before = 0.0, log_likelihood_after = 0.0;
  bool operator==(const SatSpeaker&) const = default;
};

// `rounds` rounds from `mapper` (trained on the untransformed input): audio[i] is sequence i of the
// mapper's audio input, speakers[i] its speaker (at least two distinct); `retrain` trains a mapper
// further on audio input sequences (the caller's visual side and options). `last` receives the last
// round's speakers, in order of first appearance.
using Retrain = std::function<hmm::CrossModalHmm(const hmm::CrossModalHmm& current, const hmm::SequenceSet& audio)>;
hmm::CrossModalHmm speaker_adaptive_training(hmm::CrossModalHmm mapper, const std::vector<RowMatrix>& audio,
                                             const std::vector<std::string>& speakers, const SatOptions& options, int threads,
                                             const Retrain& retrain, std::vector<SatSpeaker>* last = nullptr);

}  // namespace avmap::pipeline
