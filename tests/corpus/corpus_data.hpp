// The data folder the corpus tests read (AVMAP_DATA_DIR, set by tests/CMakeLists.txt).
#pragma once

#include <filesystem>

namespace avmap::test {
inline const std::filesystem::path kData = AVMAP_DATA_DIR;
}  // namespace avmap::test
