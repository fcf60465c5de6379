// A trained audio-to-visual model: the feature pipeline (feature set,
// context, optional LDA, audio normalisation, visual PCA) fitted on the
// training split, and the cross-modal mapper trained on its output; saved
// as one versioned .npz.
#pragma once

#include "avmap/features/metrics.hpp"
#include "avmap/features/transforms.hpp"
#include "avmap/hmm/cross_modal.hpp"
#include "avmap/pipeline/dataset.hpp"

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace avmap::pipeline {

inline constexpr int kAvModelFormatVersion = 1;

struct AvModelOptions {
  std::string features = "lda";  // pp | lpc | lsf | mfcc | pcbf | comb | lda (LDA of COMB)
  bool context = true;
  int lda_dims = 10;
  int lda_codewords = 32;
  int pca_components = 4;
  hmm::MapperOptions mapper;
};

struct AvModel {
  std::string features;
  bool context = true;
  int context_offset = 5;
  double sample_rate = 16000.0;
  double frame_rate = 60.0;
  std::string motion_format;
  std::vector<std::string> visual_channels;
  std::vector<std::string> articulator_names;
  std::vector<std::pair<Eigen::Index, Eigen::Index>> articulator_columns;  // into visual_channels
  std::optional<features::LinearDiscriminant> lda;
  features::Normalizer audio_normalizer;
  features::PrincipalComponents pca;
  hmm::CrossModalHmm mapper;

  // The mapper's audio input for one utterance's features.
  RowMatrix audio_vectors(const features::AudioFeatures& audio) const;

  struct Prediction {
    RowMatrix components;    // T × PCA components
    RowMatrix positions;     // T × visual channels (back-projected, mm)
    RowMatrix articulators;  // T × articulators (mm)
  };
  Prediction predict(const features::AudioFeatures& audio, hmm::SynthesisReport* report = nullptr) const;
};

// Fits the transforms on `train` and trains the mapper. Throws avmap::Error on
// an unknown feature set or empty training data.
AvModel train_av_model(const std::vector<UtteranceStreams>& train, const Corpus& corpus, const DatasetOptions& data,
                       const AvModelOptions& options, const hmm::IterationCallback& on_iteration = {},
                       hmm::TrainingReport* report = nullptr);

void save_av_model(const std::filesystem::path& path, const AvModel& model);
AvModel load_av_model(const std::filesystem::path& path);

struct AvEvaluation {
  std::vector<std::string> ids;
  features::Evaluation articulators;  // per articulator: CC, NMSE per sentence and pooled
  std::vector<hmm::SynthesisReport> reports;  // per utterance
};
// Predicts every utterance in parallel (on `threads` threads; 0: in the
// calling task arena) and scores its articulators.
AvEvaluation evaluate_av_model(const AvModel& model, const std::vector<UtteranceStreams>& utterances, bool mean_filter,
                               int threads = 0);

}  // namespace avmap::pipeline
