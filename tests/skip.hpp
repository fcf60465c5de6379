// Honest skips for the test programs (tests/main.cpp).
#pragma once

#include <atomic>
#include <filesystem>

namespace avmap::test {

// The exit status ctest reads as "Skipped".
inline constexpr int kSkipReturnCode = 77;
std::atomic<int>& skipped_cases();
std::filesystem::path& required_folder();
// Every test of this program needs `folder`; without it the program skips.
inline bool require_folder(const std::filesystem::path& folder) {
  required_folder() = folder;
  return true;
}


// Ends the current test case as skipped, saying why.
#define AVMAP_SKIP(reason)                      \
  do {                                          \
    ++::avmap::test::skipped_cases();           \
    WARN("SKIPPED: " << reason);                \
    return;                                     \
  } while (0)

}  // namespace avmap::test
