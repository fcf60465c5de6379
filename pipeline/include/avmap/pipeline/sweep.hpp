// Parameter sweeps over audio-to-visual models: a grid of configurations
// (speaker × method × features × context × N × M × covariance and its
// regularisation × seed), each
// trained on the training split and scored on the evaluation splits, run in
// parallel, one CSV row per configuration, resumable (a configuration whose
// row is already in the file is not run again).
//
// LMS-HMM and HMMI share their joint HMM: configurations that differ only in
// that method are trained once and evaluated with both synthesis methods.
#pragma once

#include "avmap/pipeline/av_model.hpp"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <string>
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
  std::string to_string() const;
  // The field of the model it trains: the training selection and normalisation alone.
  SpeakerField trained() const { return {train, train, normalization, {}}; }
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

  // The configuration columns of its CSV row ("CXYF,hmmi,lda,1,24,1,full,1").
  std::string key() const;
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

struct SweepOptions {
  std::string train_split = "train";
  std::vector<std::string> eval_splits = {"validation", "test"};
  DatasetOptions data;
  AvModelOptions model;  // everything but what the grid sets
  int threads = 0;       // 0: all cores
};

// The cost model of the schedule and of the ETA: the Baum-Welch work of
// training the configuration's model, frames × N × M × d² with d the
// dimension of the HMM it trains ([a; v] for LMS-HMM and HMMI, [v, Δv] and
// the remapped audio for R-HMM), in arbitrary units.
double training_cost(const SweepConfig& config, Eigen::Index frames, const FrontEnd& front_end, const AvModelOptions& model);

struct SweepProgress {
  double cost_done = 0.0;   // of the configurations reported so far (rows and failures)
  double cost_total = 0.0;  // of every configuration this run does
  int visual_models_trained = 0;  // R-HMM visual HMMs this process has trained so far (one per speaker, N, M, cov, seed)
};

struct SweepRow {
  SweepConfig config;
  int iterations = 0;
  bool converged = false;
  double log_likelihood = 0.0;  // per training frame, at the last iteration
  double train_seconds = 0.0;   // transforms + HMM training (shared by LMS-HMM and HMMI)
  double synth_seconds = 0.0;   // synthesis of every evaluation utterance, one thread's worth of work
  double hmmi_iterations = 0.0;  // mean EM iterations per utterance (HMMI only)
  int decreases = 0;             // Baum-Welch iterations that lowered the log-likelihood
  int hmmi_cap_hits = 0;         // evaluation utterances whose HMMI EM stopped at the iteration cap
  int hmmi_decreases = 0;        // HMMI M-steps that lowered log p(a, v̂ | λ), over those utterances
  // Per evaluation split, per articulator: pooled CC and NMSE and the
  // sentence-mean CC.
  struct Scores {
    std::vector<double> cc, nmse, cc_sentence;
    double mean_cc() const;  // over the articulators (the paper's "average CC")
  };
  std::vector<Scores> splits;  // in SweepOptions::eval_splits order
};

// The CSV header for these splits and articulators.
std::string sweep_header(const std::vector<std::string>& eval_splits, const std::vector<std::string>& articulators);
std::string format_sweep_row(const SweepRow& row);
// The row of a configuration that failed: its columns, empty results, and in
// the last column ("error") the message (commas as ';', on one line).
std::string format_failed_sweep_row(const SweepConfig& config, const std::string& error, const std::string& header);
// Whether a line of a sweep file is a failed configuration's (a rerun retries it).
bool sweep_row_failed(const std::string& line);

// The configurations of an existing sweep file: key → its CSV line.
// A missing file is an empty sweep. A file written before the error column
// existed (and before the decreases, hmmi_cap_hits and hmmi_decreases
// columns) is read with those fields empty (not recorded), and `upgraded`
// (when given) says so. Throws
// avmap::Error naming the file if its header differs otherwise (another
// grid's splits or articulators).
std::map<std::string, std::string> read_sweep_file(const std::filesystem::path& path, const std::string& header,
                                                   bool* upgraded = nullptr);

// Runs the configurations of `configs` whose key is not in `done`, in
// parallel. Each speaker selection's splits are loaded once (`on_loaded` is
// told each, with the utterances the corpus policy skipped); `on_row` is
// called (serialised) as each configuration finishes, `on_error` for one
// whose training or evaluation threw (the sweep goes on).
struct SweepCallbacks {
  std::function<void(const std::string& speaker, const std::string& split, const Dataset& data)> on_loaded;
  std::function<void(const SweepRow& row, const SweepProgress& progress)> on_row;
  std::function<void(const SweepConfig& config, const std::string& error, const SweepProgress& progress)> on_error;
};
void run_sweep(const Corpus& corpus, const std::vector<SweepConfig>& configs, const std::set<std::string>& done,
               const SweepOptions& options, const SweepCallbacks& callbacks);

// The articulators of a corpus format that a sweep scores.
std::vector<std::string> sweep_articulators(const Corpus& corpus);

}  // namespace avmap::pipeline
