// .npy images: header, dtype, shape, payload, conversions.
#include "avmap/io/npy.hpp"
#include "avmap/io/sequences_file.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  avmap::fuzz::refuse_only_with_error([&] {
    const avmap::io::NpyArray a = avmap::io::parse_npy(avmap::fuzz::bytes(data, size), "fuzz.npy");
    avmap::fuzz::refuse_only_with_error([&] { a.to_doubles("fuzz.npy"); });
    avmap::fuzz::refuse_only_with_error([&] { a.to_int64("fuzz.npy"); });
    avmap::fuzz::refuse_only_with_error([&] { a.to_bytes_string("fuzz.npy"); });
  });
  // The same bytes as a sequences file, read whole and (by rows) in part.
  const auto path = avmap::fuzz::as_file(data, size, ".npy");
  avmap::fuzz::refuse_only_with_error([&] { avmap::io::load_sequences(path); });
  avmap::fuzz::refuse_only_with_error([&] {
    const avmap::io::SequencesFile file(path);
    if (file.size() > 0) file.read(0, 1);
  });
  return 0;
}
