// MATLAB v5 files through avmap's structural check and matio: the
// STEM-E2VA reader and the Haskins MVIEW struct reader.
#include "avmap/io/motion.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace avmap;
  const auto path = fuzz::as_file(data, size, ".mat");
  fuzz::refuse_only_with_error([&] { io::read_stem_e2va(path); });
  fuzz::refuse_only_with_error([&] {
    io::Audio audio;
    io::read_mview(path, &audio);
  });
  return 0;
}
