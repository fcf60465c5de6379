// A trained audio-to-visual model (the "bundle"): the front end that makes
// the audio features, the feature set and context, the transforms fitted on
// the training split (LDA, audio normalisation, visual PCA), the visual
// layout, the cross-modal mapper trained on their output, and which
// utterances it was trained on and which it skipped; saved as one versioned
// .npz (av_model_file.hpp).
#pragma once

#include "avmap/features/metrics.hpp"
#include "avmap/features/transforms.hpp"
#include "avmap/hmm/cmllr.hpp"
#include "avmap/hmm/cross_modal.hpp"
#include "avmap/pipeline/dataset.hpp"
#include "avmap/pipeline/speaker_adaptive_training.hpp"
#include "avmap/pipeline/vtln_training.hpp"
#include "avmap/pipeline/speaker_normalization.hpp"

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

struct AvModelOptions {
  std::string features = "lda";  // pp | lpc | lsf | mfcc | pcbf | comb | lda (LDA of COMB)
  bool context = true;
  int lda_dims = 10;
  int lda_codewords = 32;
  int pca_components = 4;
  Normalization normalization = Normalization::none;  // speaker_normalization.hpp
  SatOptions sat;  // speaker-adaptive training over the training speakers (speaker_adaptive_training.hpp)
  hmm::MapperOptions mapper;
  // R-HMM: where the visual HMM comes from when the caller has it or shares it (a sweep over feature
  // sets trains it once per training set, N, M, covariance and seed); given the training set's visual
  // PCA sequences and the mapper options, it returns the HMM train_visual_model would train and fills the
  // report. Empty: trained here.
  std::function<hmm::GmmHmm(const hmm::SequenceSet& visual, const hmm::MapperOptions& options, hmm::TrainingReport* report)>
      visual_model;
};

// A bundle adapted to a new voice (adaptation.hpp), from the target speaker's audio alone (never its
// motion), by one of
//   cmllr      a constrained-MLLR transform x ↦ A x + b of the mapper's audio input that maximises
//              that audio's likelihood under the mapper's audio HMM (hmm/cmllr.hpp). The HMMs are not
//              changed: every method synthesises from the transformed vectors, so R-HMM's audio
//              Viterbi, LMS-HMM's regression E[v | a] and HMMI's and MLPG's EM all see audio that
//              looks like the training speaker's;
//   map        MAP adaptation of the audio means (hmm/map_adaptation.hpp; the joint model's audio
//              means follow, its covariances and so its regressions are kept);
//   cmllr+map  the transform, then MAP on the transformed audio;
//   mllr       one affine transform of the audio means (hmm/mllr.hpp);
//   mllr+var   that, then one variance transform Û_k = L_k H L_kᵀ of the audio covariances (hmm/mllr.hpp:
//              the joint model's audio block mapped by L_k H^½ L_k⁻¹, so its regressions undo the map);
// each optionally after VTLN ("vtln+cmllr", …; "vtln" alone is method none): the front end's warp
// factor α (features/vtln.hpp) chosen on a grid by the audio HMM's likelihood of the warped input,
// which the adapted bundle's front end then applies to everything it reads (so synth, eval, stream,
// render and Python all see the warped features), and the method estimated on the warped audio.
enum class AdaptationMethod { none, cmllr, map, cmllr_map, mllr, mllr_variances };
std::string_view to_string(AdaptationMethod method) noexcept;  // "none", "cmllr", "map", "cmllr+map", "mllr", "mllr+var"
// The method with VTLN in front: "vtln+cmllr", "vtln" (none), or the method alone.
std::string adaptation_name(bool vtln, AdaptationMethod method);
// The inverse of adaptation_name; throws naming `who` on an unknown name, and on "none" without VTLN.
AdaptationMethod parse_adaptation_method(std::string_view text, std::string_view who, bool& vtln);

struct AudioAdaptation {
  AdaptationMethod method = AdaptationMethod::cmllr;
  bool vtln = false;
  double warp = 1.0;                 // VTLN's α (1 without VTLN): the bundle's front end reads the target at it
  std::vector<double> warps, warp_log_likelihoods;  // VTLN's grid and each warp's log-likelihood per frame
  hmm::TransformForm form = hmm::TransformForm::full;
  hmm::FeatureTransform transform;  // the identity for map, mllr and with regression classes
  // CMLLR with regression classes: a transform per class and each audio component's class (empty: one
  // global transform, `transform`); the model-space form of them is `mapper`.
  std::vector<hmm::FeatureTransform> class_transforms;
  std::vector<int> component_classes;
  double prior_weight = 0.0;        // τ (map, cmllr+map)
  Eigen::MatrixXd mean_transform;   // MLLR's W = [A b], d × (d + 1): audio_means = A μ + b (mllr, mllr+var; empty otherwise)
  Eigen::MatrixXd variance_transform;  // MLLR's H, d × d (mllr+var; empty otherwise)
  Eigen::MatrixXd audio_means;      // d×K adapted audio means (map, cmllr+map, mllr); empty for cmllr
  hmm::CrossModalHmm mapper;        // the bundle's mapper with audio_means (and H), prepared (rebuilt on load)
  std::string source;      // what it was estimated on, in words
  long frames = 0;         // of audio it was estimated on
  int iterations = 0;      // EM iterations (CMLLR's and MAP's)
  bool converged = false;
  int decreases = 0;
  double log_likelihood_before = 0.0, log_likelihood_after = 0.0;  // per frame: unadapted, adapted
  bool adapts_means() const noexcept { return audio_means.size() > 0; }
  // Whether synthesis uses `mapper` (adapted means, or regression classes).
  bool adapts_model() const noexcept { return adapts_means() || !class_transforms.empty(); }
};

struct AvModel {
  std::string features = "lda";
  bool context = true;
  int lda_dims = 10, lda_codewords = 32, pca_components = 4;
  FrontEnd front_end;
  std::string motion_format;
  VisualLayout layout;
  std::optional<features::LinearDiscriminant> lda;
  features::Normalizer audio_normalizer;
  features::PrincipalComponents pca;
  hmm::CrossModalHmm mapper;
  std::string corpus;                      // name of the corpus it was trained on
  std::vector<std::string> trained_on;     // utterance ids
  std::vector<SkippedUtterance> skipped;   // by the corpus policy, with the reason
  // Speaker normalisation: how, and each training speaker's statistics (empty when none).
  Normalization normalization = Normalization::none;
  std::vector<SpeakerStatistics> speakers;
  // Speaker-adaptive training: its settings (rounds 0: none) and its last round's speakers.
  SatOptions sat;
  std::vector<SatSpeaker> sat_speakers;
  // Pooled training with each training speaker warped (vtln_training.hpp; empty: none).
  std::vector<SpeakerWarp> speaker_warps;
  // Adaptation to a new voice (empty: none): its transform is applied to the mapper's audio input by
  // project_audio, and synthesis uses synthesis_mapper(); front_end.audio.warp is its VTLN warp (1
  // without). Set and cleared through adapt() and unadapted(), which keep the two together.
  std::optional<AudioAdaptation> adaptation;
  void adapt(AudioAdaptation adaptation);
  AvModel unadapted() const;
  // The mapper synthesis uses: the adaptation's when it adapts the model, else `mapper`.
  const hmm::CrossModalHmm& synthesis_mapper() const noexcept {
    return adaptation && adaptation->adapts_model() ? adaptation->mapper : mapper;
  }

  // A training speaker's statistics, or null.
  const SpeakerStatistics* statistics_of(std::string_view speaker) const;
  // The training speakers' average statistics (mean of their means and of their scales).
  features::Normalizer average_audio() const;
  features::Normalizer average_visual() const;
  // A target's statistics from recordings of it (their audio features and visual vectors).
  TargetStatistics target_statistics(const std::vector<const UtteranceStreams*>& recordings, std::string source) const;
  // What a normalised model knows of a speaker: its training statistics, or nothing.
  TargetStatistics known_target(std::string_view speaker) const;
  // The statistics a prediction for `target` uses (normalised models): audio, the target's (speaker
  // normalisation) or, null, each utterance's own; visual, the target's or the training speakers'
  // average. describe() says which, in words.
  const features::Normalizer* audio_statistics(const TargetStatistics& target) const;
  features::Normalizer visual_statistics(const TargetStatistics& target) const;
  // `unknown_audio`: how the audio is normalised without the target's statistics.
  std::string describe(const TargetStatistics& target, std::string_view unknown_audio = "audio per utterance") const;

  // The mapper's audio input for one utterance's features (for a normalised model, with the target's
  // audio statistics or the utterance's own).
  RowMatrix audio_vectors(const features::AudioFeatures& audio, const TargetStatistics& target = {}) const;
  // Its two steps: the feature set's vectors, with the context at `context_offset` frames (a stream's
  // three-row window uses 1), and the fitted LDA and normalisation of such vectors, row by row (and
  // the adaptation's transform, when the bundle has one).
  RowMatrix raw_audio_vectors(const features::AudioFeatures& audio, int context_offset) const;
  RowMatrix project_audio(ConstRowMatrixRef raw) const;

  struct Prediction {
    RowMatrix components;    // T × PCA components
    RowMatrix positions;     // T × layout channels (back-projected, mm)
    RowMatrix articulators;  // T × layout articulators (mm), from `positions`
  };
  Prediction predict(const features::AudioFeatures& audio, hmm::SynthesisReport* report = nullptr,
                     const TargetStatistics& target = {}) const;
  // The front end on a recording (resampled to the model's rate), then
  // predict; throws naming `where` when it is too short for the context.
  Prediction predict(const io::Audio& audio, std::string_view where, hmm::SynthesisReport* report = nullptr,
                     const TargetStatistics& target = {}) const;
  // A normalised model's components (T × PCA) of visual vectors (mm) of `target`, as predict makes them.
  RowMatrix visual_components(ConstRowMatrixRef visual, const TargetStatistics& target = {}) const;
};

// Fits the transforms on `train` and trains the mapper; the bundle records
// the front end of `data`, the corpus's layout and which utterances were
// used and skipped. Throws avmap::Error on an unknown feature set or
// settings the data cannot carry.
AvModel train_av_model(const Dataset& train, const Corpus& corpus, const DatasetOptions& data, const AvModelOptions& options,
                       const hmm::IterationCallback& on_iteration = {}, hmm::TrainingReport* report = nullptr);

// Throws naming `who` unless the corpus's visual vector is the model's
// (same channels in the same order).
void check_compatible(const AvModel& model, const Corpus& corpus, std::string_view who);

// Synthesis of many recordings in parallel: each is read (by `read`, e.g. an
// audio file or a corpus utterance's audio) and predicted. A recording that
// cannot be read or is too short gets its error instead of a prediction.
struct Recording {
  std::string id;
  std::string source;  // what `read` reads, for messages
  std::function<io::Audio()> read;
};
// An audio file (source: its path), and a corpus utterance's audio (source: its audio file, or its motion
// file when the audio comes from there); `corpus` must outlive the recording.
Recording file_recording(std::string id, const std::string& path);
Recording utterance_recording(const Corpus& corpus, const Utterance& utterance);
struct SynthesisResult {
  std::string id, source;
  std::optional<AvModel::Prediction> prediction;  // empty on error
  hmm::SynthesisReport report;
  std::string error;
  std::string warning;  // low_rate_warning, when the audio is below the model's rate
};
// With mean_filter, every predicted trajectory is smoothed by the paper's
// 3-frame mean filter (features::mean_filter3). With `processes` (mpirun),
// the recordings are shared out over the ranks and every rank gets every
// result (each recording's is the same on any rank).
class Processes;
std::vector<SynthesisResult> synthesize_recordings(const AvModel& model, const std::vector<Recording>& recordings, bool mean_filter,
                                                   int threads = 0, const TargetStatistics& target = {}, Processes* processes = nullptr);

struct AvEvaluation {
  std::vector<std::string> ids;
  features::Evaluation articulators;  // per articulator: CC, NMSE per sentence and pooled
  features::Evaluation positions;     // per visual channel (back-projected positions)
  features::Evaluation components;    // per PCA component (truth projected by the model's PCA)
  // Per articulator: the predictions' mean squared second difference over the measured trajectories'
  // (features::roughness; the synthetic study's smoothness), before any mean filter.
  Eigen::VectorXd roughness;
  std::vector<hmm::SynthesisReport> reports;  // per utterance
  std::vector<SkippedUtterance> skipped;      // of the dataset
};
// Predicts every utterance in parallel (on `threads` threads; 0: in the
// calling task arena) and scores it; the truth's articulators are measured
// from its visual vector exactly as the prediction's.
// `predict`, when given, makes utterance i's prediction instead of
// AvModel::predict on its features (a stream's, evaluate_streamed).
// A normalised model predicts each utterance for its speaker's entry of
// `targets` (a speaker not there is unknown).
using UtterancePredictor = std::function<AvModel::Prediction(std::size_t utterance, hmm::SynthesisReport* report)>;
// With `processes` (mpirun) the predictions are shared out over the ranks by
// frames and every rank scores them all: the same evaluation for any number of ranks.
AvEvaluation evaluate_av_model(const AvModel& model, const Dataset& data, bool mean_filter, int threads = 0,
                               const UtterancePredictor& predict = {}, const TargetMap& targets = {}, Processes* processes = nullptr);

// The targets of an evaluation of these speakers: each speaker's statistics from its utterances in
// `recordings` where it has any there (source: `what`, e.g. "validation split"), else what the model
// knows of it (a training speaker), else unknown. Empty for a model that is not normalised.
TargetMap evaluation_targets(const AvModel& model, const std::vector<std::string>& speakers, const Dataset* recordings,
                             std::string_view what);

}  // namespace avmap::pipeline
