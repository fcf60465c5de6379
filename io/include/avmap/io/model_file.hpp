// GMM-HMM model files: a versioned .npz archive that numpy reads directly.
//
// Members (K = N·M components, d dimensions; float64 unless noted):
//   meta            |S scalar: JSON {"format": "avmap-gmm-hmm", "version": 1,
//                   "states": N, "mixtures": M, "dim": d,
//                   "covariance": "full"|"diag", "topology": "ergodic"|"left-to-right"}
//   log_initial     (N,)      log π
//   log_transition  (N, N)    log A, row = from-state
//   log_weights     (N, M)    log c
//   means           (K, d)    row k = μ_k, k = j·M + m
//   covariances     (K, d, d) full models, or
//   variances       (K, d)    diagonal models
// Python: z = np.load("model.npz"); meta = json.loads(z["meta"].item()).
// Several models can share one archive under distinct member prefixes
// ("audio/", "visual/", …), as the mapper files do.
#pragma once

#include "avmap/hmm/model.hpp"
#include "avmap/io/npy.hpp"

#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace avmap::io {

inline constexpr int kModelFormatVersion = 1;
inline constexpr std::string_view kModelFormatName = "avmap-gmm-hmm";

using NpzMembers = std::vector<std::pair<std::string, std::string>>;

// Appends the members of `model` under `prefix` to `members`.
void add_model_members(NpzMembers& members, const hmm::GmmHmm& model, std::string_view prefix = "");
// Reads a model from archive members under `prefix`; `where` names the file.
hmm::GmmHmm model_from_members(const std::map<std::string, NpyArray>& arrays, std::string_view prefix,
                               std::string_view where);

// Written atomically. Round-trips exactly (raw IEEE doubles).
void save_model(const std::filesystem::path& path, const hmm::GmmHmm& model);
// Throws avmap::Error naming the file when it is missing, truncated, corrupt
// (CRC), of another format or version, or inconsistent.
hmm::GmmHmm load_model(const std::filesystem::path& path);

}  // namespace avmap::io
