// The text motion readers: MOCHA-TIMIT ASCII EMA, X-ray Microbeam .txy and
// marker CSV, each on the same bytes.
#include "avmap/io/motion.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace avmap;
  const auto path = fuzz::as_file(data, size, ".txt");
  fuzz::refuse_only_with_error([&] { io::read_mocha_ema(path); });
  fuzz::refuse_only_with_error([&] { io::read_xrmb(path); });
  fuzz::refuse_only_with_error([&] { io::read_marker_csv(path, 100.0); });
  fuzz::refuse_only_with_error([&] {
    io::Motion m = io::read_marker_csv(path, 60.0);
    io::resample_motion(m, 250.0, 50);
  });
  return 0;
}
