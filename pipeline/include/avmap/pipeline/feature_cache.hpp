// An on-disk cache of named feature matrices, keyed by the content of the
// input files and the settings that produced them, so that sweeps do not
// recompute features. Entries are .npz files named by the key; an entry that
// cannot be read is a miss (and is rewritten by the next store).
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

  // The key of a computation: the content of every input file (empty paths
  // are skipped) and a settings string (e.g. JSON of the options and a code
  // version).
  static std::string key(const std::vector<std::filesystem::path>& inputs, std::string_view settings);

  // The entry's matrices, or nothing when there is no entry. An entry that
  // exists but cannot be read is also nothing, with `problem` (when given)
  // set to what is wrong with it, naming its file.
  std::optional<std::map<std::string, RowMatrix>> load(const std::string& key, std::string* problem = nullptr) const;
  void store(const std::string& key, const std::map<std::string, RowMatrix>& matrices) const;

  std::filesystem::path path_of(const std::string& key) const { return folder_ / (key + ".npz"); }
  const std::filesystem::path& folder() const noexcept { return folder_; }

 private:
  std::filesystem::path folder_;
};

}  // namespace avmap::pipeline
