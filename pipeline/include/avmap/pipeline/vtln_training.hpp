// Pooled training with each training speaker warped (SPEC §1.7, VTLN: "training speakers warped too when
// pooling"): the first speaker of the selection is the reference voice (α = 1). A mapper with the same
// options is trained on its utterances alone, and every other training speaker's warp α_s is chosen as
// `adapt --adapt-method vtln` chooses a new voice's (the grid, that mapper's audio HMM, the speaker's
// training audio). The features are then read again, each speaker's at its α_s, and the pooled bundle
// (transforms and mapper) trained on them. Its front end stays unwarped: the canonical voice is the
// reference's, and a new voice is warped to it by adapt's VTLN. The bundle records the warps.
//
// Why a reference speaker and not the pooled model (Lee & Rose's procedure with many speakers): with a few
// speakers the unwarped pooled model gives each speaker states of its own, and every speaker is then best
// at α = 1 (measured on two tiny-corpus voices a factor 1.15 apart: both 1.00).
#pragma once

#include "avmap/pipeline/corpus.hpp"
#include "avmap/pipeline/dataset.hpp"

#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

struct AvModelOptions;

struct VtlnTrainingOptions {
  bool enabled = false;
  double warp_low = 0.80, warp_high = 1.20, warp_step = 0.02;
};

struct SpeakerWarp {
  std::string speaker;
  double warp = 1.0;
  long frames = 0;                              // of training audio it was chosen on
  double log_likelihood_unwarped = 0.0, log_likelihood_warped = 0.0;  // per frame, under the pooled mapper
  bool operator==(const SpeakerWarp&) const = default;
};

// Each speaker of `unwarped` (the pooled training set, read unwarped from the selection `utterances` with
// `data`) with its warp: 1 for the first, the others' under the mapper `model` options train on the first's
// utterances. At least two speakers.
std::vector<SpeakerWarp> training_warps(const Corpus& corpus, const std::vector<Utterance>& utterances, const Dataset& unwarped,
                                        const DatasetOptions& data, const AvModelOptions& model, const VtlnTrainingOptions& options);

// The selection read again, each speaker's utterances at its warp (data.front_end's warp 1 elsewhere),
// in the selection's order.
Dataset warped_dataset(const Corpus& corpus, const std::vector<Utterance>& utterances, const DatasetOptions& data,
                       const std::vector<SpeakerWarp>& warps, std::string_view who);

}  // namespace avmap::pipeline
