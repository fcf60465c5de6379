// Cross-modal mapper files: a versioned .npz holding the mapper's HMMs as
// model members (model_file.hpp) under prefixes.
//
//   meta     |S scalar: JSON {"format": "avmap-mapper", "version": 1,
//            "method": "rhmm"|"lms"|"hmmi", "audio_dim": D, "visual_dim": K,
//            "hmmi_max_iterations": n, "hmmi_tolerance": x}
//   visual/* R-HMM: the HMM on [v, Δv] (2K dims)
//   audio/*  R-HMM: the remapped audio HMM
//   joint/*  LMS-HMM and HMMI: the HMM on [a; v] (the audio HMM is its marginal)
// Python: z = np.load("mapper.npz"); z["joint/means"], …
#pragma once

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/io/model_file.hpp"

#include <filesystem>

namespace avmap::io {

inline constexpr int kMapperFormatVersion = 1;
inline constexpr std::string_view kMapperFormatName = "avmap-mapper";

void add_mapper_members(NpzMembers& members, const hmm::CrossModalHmm& mapper);
hmm::CrossModalHmm mapper_from_members(const std::map<std::string, NpyArray>& arrays, std::string_view where);

// Written atomically; round-trips exactly.
void save_mapper(const std::filesystem::path& path, const hmm::CrossModalHmm& mapper);
hmm::CrossModalHmm load_mapper(const std::filesystem::path& path);

}  // namespace avmap::io
