// The bundle's file (av_model.hpp): one .npz, written atomically.
//
//   meta        |S scalar, JSON: {"format": "avmap-av-model", "version": 3,
//               "features", "context", "lda_dims", "lda_codewords",
//               "pca_components", "front_end": {…} (front_end.hpp),
//               "motion_format", "layout": {"channels", "articulators"},
//               "corpus", "trained_on": [ids], "skipped": [{"id", "reason"}],
//               "normalization": "none" | "speaker" | "utterance",
//               "speakers": [{"speaker", "frames"}],
//               "adaptation" (when adapted): {"method": "cmllr" | "map" | "cmllr+map",
//               "form", "prior_weight", "source",
//               "frames", "iterations", "converged", "decreases",
//               "log_likelihood_before", "log_likelihood_after"}}
//   mapper/*    the mapper (mapper_file.hpp)
//   audio/*     normaliser and (LDA) the discriminant (transform_file.hpp)
//   visual/*    the PCA
//   speaker/<i>/audio/*, speaker/<i>/visual/*
//               the i-th training speaker's statistics (normalised models)
//   adaptation/transform_matrix, adaptation/transform_offset
//               the adaptation's transform (adapted bundles; the identity for map)
//   adaptation/audio_means
//               d×K adapted audio means (map, cmllr+map)
// Version 1 files (sample rate, frame rate and context offset only, every
// other front-end setting at its default then), version 2 files (no
// normalisation) and version 3 files (no adaptation) are read too.
#pragma once

#include "avmap/pipeline/av_model.hpp"

#include <filesystem>

namespace avmap::pipeline {

inline constexpr int kAvModelFormatVersion = 4;

void save_av_model(const std::filesystem::path& path, const AvModel& model);
// Throws avmap::Error naming the file on anything it cannot read or whose parts do not fit together
// (dimensions of the mapper, transforms and statistics, the layout, the feature set).
AvModel load_av_model(const std::filesystem::path& path);

}  // namespace avmap::pipeline
