// A sweep's grid (sweep.hpp): the configurations — speaker field × method ×
// features × context × N × M × covariance and its regularisation × seed —
// their text in a sweep file's first columns, their expansion from the
// axes, and the bundle options each trains with.
#pragma once

#include "avmap/pipeline/av_model.hpp"

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

// A covariance type and its regularisation as the covariance column writes
// them: "full" or "diag" for the default (HTK's vFloor at 1e-3 of the global
// variance), else "full+eigen:0.01", "full+additive:0.001",
// "full+shrink:0.001:100", … (kernels/regularize.hpp, SPEC §1.6).
struct CovarianceSpec {
  hmm::CovarianceType type = hmm::CovarianceType::full;
  kernels::CovarianceRegularization regularization;
  std::string to_string() const;
  bool operator==(const CovarianceSpec&) const = default;
};
CovarianceSpec parse_covariance_spec(std::string_view text, std::string_view who);

// A configuration's speaker field, TRAIN[>EVAL][:NORM][@SPLIT]:
//   TRAIN   the training selection: one speaker, "A+B" (pooled) or "all";
//   >EVAL   the selection evaluated (cross-speaker), by default TRAIN;
//   :NORM   speaker normalisation, "speaker" or "utterance" (speaker_normalization.hpp; default none);
//   @SPLIT  the split whose utterances of each evaluated speaker give its statistics (a recording of the
//           target); without it a training speaker uses the model's statistics and another is unknown.
// "CXYF", "CXYF>DPM", "CXYF:speaker>DPM@validation" … (the order of the parts is free).
struct SpeakerField {
  std::string train, eval;
  Normalization normalization = Normalization::none;
  std::string target_split;
  std::string adaptation;  // "~cmllr", "~vtln+mllr", …: the model adapted to the evaluated speaker (empty: not)
  std::string to_string() const;
  // The field of the model it trains: the training selection and normalisation alone.
  SpeakerField trained() const { return {train, train, normalization, {}, {}}; }
};
SpeakerField parse_speaker_field(const std::string& field, std::string_view who);

struct SweepConfig {
  std::string speaker;  // a SpeakerField
  hmm::MappingMethod method = hmm::MappingMethod::hmmi;
  std::string features = "lda";
  bool context = true;
  int states = 8;
  int mixtures = 1;
  CovarianceSpec covariance;
  std::uint64_t seed = 0;

  // The configuration columns of its CSV row ("CXYF,hmmi,lda,1,24,1,full,1"), and back.
  std::string key() const;
  static SweepConfig parse(const std::vector<std::string>& columns, std::string_view who);
  // The same in words, for progress lines ("CXYF hmmi lda context=on N=24 M=1 full seed=1").
  std::string label() const;
};

// The names of the configuration columns (the first of a sweep file's header, and of `sweep --list`).
inline constexpr std::string_view kSweepConfigColumns = "speaker,method,features,context,states,mixtures,covariance,seed";

// The most configurations one grid may expand to (a sweep of more is refused before anything is
// allocated for it; split it into several sweeps on the same file).
inline constexpr double kMaxSweepConfigurations = 1e6;

struct SweepGrid {
  std::vector<std::string> speakers;       // training selections (or whole speaker fields)
  std::vector<std::string> eval_speakers;  // each training selection evaluated on each of these (empty: on itself)
  std::vector<Normalization> normalizations = {Normalization::none};
  std::string target_split;                // of normalised configurations (SpeakerField)
  std::vector<std::string> adaptations;    // adaptation methods to the evaluated speaker ("none": unadapted; empty: none)
  std::vector<hmm::MappingMethod> methods;
  std::vector<std::string> features;
  std::vector<bool> contexts;
  std::vector<int> states;
  std::vector<int> mixtures;
  std::vector<CovarianceSpec> covariances;
  std::vector<std::uint64_t> seeds;

  // Every combination, in grid order, duplicates removed. Throws avmap::Error
  // on an empty axis, an unknown feature set (listing the valid ones), N or
  // M < 1, a speaker name that cannot be a CSV field, or a grid of more than
  // kMaxSweepConfigurations.
  std::vector<SweepConfig> expand() const;
};

// The bundle options a configuration trains with: `base` (what the grid does not set) with the
// configuration's normalisation, features, context, method, N, M, covariance type and regularisation,
// and seed.
AvModelOptions options_for(const SweepConfig& config, const AvModelOptions& base);

}  // namespace avmap::pipeline
