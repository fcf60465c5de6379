// The CSV of predicted trajectories that synth writes and stream writes as it
// goes: frame, time, PCA components, channel positions, articulators.
#pragma once

#include "avmap/pipeline/av_model.hpp"
#include "avmap/pipeline/corpus.hpp"

#include <fmt/format.h>

#include <string>

namespace avmap::apps {

inline std::string trajectory_csv_header(const pipeline::AvModel& model) {
  std::string csv = "frame,time";
  for (Eigen::Index c = 0; c < model.pca.components.cols(); ++c) csv += fmt::format(",pc_{}", c + 1);
  for (const auto& n : model.layout.channels) csv += "," + n;
  for (const auto& n : pipeline::articulator_names(model.layout)) csv += "," + n;
  return csv + "\n";
}

// Rows of `p`, the first numbered `first`.
inline std::string trajectory_csv_rows(const pipeline::AvModel& model, const pipeline::AvModel::Prediction& p, Eigen::Index first = 0) {
  std::string csv;
  const double rate = model.front_end.audio.framing.frame_rate;
  for (Eigen::Index t = 0; t < p.components.rows(); ++t) {
    csv += fmt::format("{},{:.6f}", first + t, double(first + t) / rate);
    for (const RowMatrix* m : {&p.components, &p.positions, &p.articulators})
      for (Eigen::Index c = 0; c < m->cols(); ++c) csv += fmt::format(",{:.6g}", (*m)(t, c));
    csv += "\n";
  }
  return csv;
}

inline std::string trajectory_csv(const pipeline::AvModel& model, const pipeline::AvModel::Prediction& p) {
  return trajectory_csv_header(model) + trajectory_csv_rows(model, p);
}

}  // namespace avmap::apps
