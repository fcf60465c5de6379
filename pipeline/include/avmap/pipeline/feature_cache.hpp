// An on-disk cache of named feature matrices, keyed by the content of the
// input files and the settings that produced them, so that sweeps do not
// recompute features. Entries are .npz files named by the key; a damaged
// entry is treated as a miss and rewritten.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

// 64-bit FNV-1a of bytes (Fowler–Noll–Vo), for cache keys.
std::uint64_t fnv1a(std::string_view bytes, std::uint64_t seed = 14695981039346656037ull) noexcept;

class FeatureCache {
 public:
  explicit FeatureCache(std::filesystem::path folder);

  // The key of a computation: the content of every input file and a
  // settings string (e.g. JSON of the options and a code version).
  static std::string key(const std::vector<std::filesystem::path>& inputs, std::string_view settings);

  std::optional<std::map<std::string, RowMatrix>> load(const std::string& key) const;
  void store(const std::string& key, const std::map<std::string, RowMatrix>& matrices) const;

  const std::filesystem::path& folder() const noexcept { return folder_; }

 private:
  std::filesystem::path folder_;
};

}  // namespace avmap::pipeline
