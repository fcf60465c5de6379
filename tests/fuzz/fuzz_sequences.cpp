// Text sequence files (frames, blank-line-separated sequences) and text lengths files.
#include "avmap/io/sequences_file.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace avmap;
  const auto path = fuzz::as_file(data, size, ".txt");
  fuzz::refuse_only_with_error([&] { io::load_sequences(path); });
  // The same bytes as a lengths file for a fixed 10-frame data set.
  static const auto frames = [] {
    const auto p = fuzz::scratch() / "frames.csv";
    io::write_file_atomically(p, "1,2\n2,3\n3,4\n4,5\n5,6\n6,7\n7,8\n8,9\n9,10\n10,11\n");
    return p;
  }();
  fuzz::refuse_only_with_error([&] { io::load_sequences(frames, path); });
  return 0;
}
