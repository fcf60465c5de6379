// Shared by the libFuzzer harnesses: the input as a file (most readers take
// a path), and the rule that avmap::Error is the one acceptable way to refuse
// an input. Anything else that escapes (another exception, a crash, a
// sanitizer report, a hang, an allocation beyond -rss_limit_mb) is a finding.
#pragma once

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <unistd.h>

#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace avmap::fuzz {

inline std::string_view bytes(const std::uint8_t* data, std::size_t size) { return {reinterpret_cast<const char*>(data), size}; }

// A per-process scratch folder (in memory where /dev/shm exists).
inline const std::filesystem::path& scratch() {
  static const std::filesystem::path folder = [] {
    std::error_code ec;
    const std::filesystem::path base = std::filesystem::is_directory("/dev/shm", ec) ? "/dev/shm" : std::filesystem::temp_directory_path();
    auto f = base / ("avmap-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(f);
    return f;
  }();
  return folder;
}

// The input as a scratch file with `extension` (written directly: the atomic
// writer's rename is not what is being tested, and it halves the speed).
inline std::filesystem::path as_file(const std::uint8_t* data, std::size_t size, const std::string& extension) {
  const auto path = scratch() / ("input" + extension);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size) std::fwrite(data, 1, size, f);
  std::fclose(f);
  return path;
}

template <class F>
void refuse_only_with_error(F&& f) {
  try {
    f();
  } catch (const avmap::Error&) {
  }
}

}  // namespace avmap::fuzz
