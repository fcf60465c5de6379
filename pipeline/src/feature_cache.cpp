#include "avmap/pipeline/feature_cache.hpp"

#include "avmap/io/files.hpp"
#include "avmap/io/npy.hpp"
#include "avmap/kernels/error.hpp"

namespace avmap::pipeline {

std::uint64_t fnv1a(std::string_view bytes, std::uint64_t seed) noexcept {
  std::uint64_t h = seed;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

FeatureCache::FeatureCache(std::filesystem::path folder) : folder_(std::move(folder)) {
  std::error_code ec;
  std::filesystem::create_directories(folder_, ec);
  if (ec) fail("{}: cannot create the feature cache folder: {}", folder_.string(), ec.message());
}

std::string FeatureCache::key(const std::vector<std::filesystem::path>& inputs, std::string_view settings) {
  std::uint64_t h = fnv1a(settings);
  for (const auto& path : inputs) {
    if (path.empty()) continue;
    const std::uint64_t content = fnv1a(io::read_file(path));
    h = fnv1a(std::string_view(reinterpret_cast<const char*>(&content), sizeof content), h);
  }
  return fmt::format("{:016x}", h);
}

std::optional<std::map<std::string, RowMatrix>> FeatureCache::load(const std::string& key, std::string* problem) const {
  const auto path = path_of(key);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return std::nullopt;
  try {
    std::map<std::string, RowMatrix> out;
    for (const auto& [name, array] : io::read_npz(path)) {
      if (array.shape.size() != 2) fail("{}: member '{}' is not a matrix", path.string(), name);
      const std::vector<double> v = array.to_doubles(path.string());
      out.emplace(name, Eigen::Map<const RowMatrix>(v.data(), array.shape[0], array.shape[1]));
    }
    return out;
  } catch (const std::exception& e) {  // whatever is wrong with it, the entry is recomputed
    if (problem) *problem = e.what();
    return std::nullopt;  // damaged entry: recompute
  }
}

void FeatureCache::store(const std::string& key, const std::map<std::string, RowMatrix>& matrices) const {
  std::vector<std::pair<std::string, std::string>> members;
  for (const auto& [name, m] : matrices) members.emplace_back(name, io::format_npy(m.data(), {m.rows(), m.cols()}));
  io::write_npz(path_of(key), members);
}

}  // namespace avmap::pipeline
