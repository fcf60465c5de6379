// .npy images: header, dtype, shape, payload, conversions.
#include "avmap/io/npy.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  avmap::fuzz::refuse_only_with_error([&] {
    const avmap::io::NpyArray a = avmap::io::parse_npy(avmap::fuzz::bytes(data, size), "fuzz.npy");
    avmap::fuzz::refuse_only_with_error([&] { a.to_doubles("fuzz.npy"); });
    avmap::fuzz::refuse_only_with_error([&] { a.to_int64("fuzz.npy"); });
    avmap::fuzz::refuse_only_with_error([&] { a.to_bytes_string("fuzz.npy"); });
  });
  return 0;
}
