// The Catch2 main of every test program, with honest skips: a test case that
// cannot run here (a SIMD target this CPU lacks, a data folder that is
// absent) calls AVMAP_SKIP, and a run whose only non-passes are skips exits
// with kSkipReturnCode, which ctest reports as "Skipped" (SKIP_RETURN_CODE),
// never as passed. A program whose every test needs a folder registers it
// with require_folder(); without it the program skips at once.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include "skip.hpp"

#include <cstdio>
#include <cstring>

namespace avmap::test {

std::atomic<int>& skipped_cases() {
  static std::atomic<int> count{0};
  return count;
}

std::filesystem::path& required_folder() {
  static std::filesystem::path folder;
  return folder;
}

}  // namespace avmap::test

int main(int argc, char** argv) {
  bool listing = false;
  for (int i = 1; i < argc; ++i) listing = listing || std::strncmp(argv[i], "--list", 6) == 0;
  const auto& folder = avmap::test::required_folder();
  std::error_code ec;
  if (!listing && !folder.empty() && !std::filesystem::is_directory(folder, ec)) {
    std::printf("SKIPPED: %s is not here (set AVMAP_DATA or give scripts/test.sh the data folder)\n", folder.c_str());
    return avmap::test::kSkipReturnCode;
  }
  const int rc = Catch::Session().run(argc, argv);
  if (rc == 0 && avmap::test::skipped_cases() > 0) return avmap::test::kSkipReturnCode;
  return rc;
}
