#include "avmap/io/npy.hpp"

#include "avmap/kernels/error.hpp"

#include <catch2/catch.hpp>

using namespace avmap::io;

TEST_CASE(".npy images round-trip and have numpy's header layout", "[io][npy]") {
  const std::vector<double> v = {1.0, -2.5, 3.25, 1e300, -0.0, 6.0};
  const std::string image = format_npy(v.data(), {2, 3});
  CHECK(image.substr(0, 6) == "\x93NUMPY");
  CHECK((10 + std::size_t(static_cast<unsigned char>(image[8]))) % 64 == 0);  // header padded to 64
  const NpyArray a = parse_npy(image, "test");
  CHECK(a.descr == "<f8");
  CHECK(a.shape == std::vector<std::int64_t>{2, 3});
  CHECK(a.to_doubles("test") == v);
  const std::vector<std::int64_t> iv = {5, -7};
  CHECK(parse_npy(format_npy(iv.data(), {2}), "t").to_int64("t") == iv);
  CHECK(parse_npy(format_npy_bytes("{\"a\": 1}"), "t").to_bytes_string("t") == "{\"a\": 1}");
}

TEST_CASE(".npy reader handles Fortran order and other dtypes", "[io][npy]") {
  // A (2, 3) float32 array in Fortran order: column-major values.
  std::string dict = "{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }";
  dict.append(64 - (10 + dict.size() + 1) % 64, ' ');
  dict += '\n';
  std::string image = std::string("\x93NUMPY\x01\x00", 8);
  image += char(dict.size() & 0xff);
  image += char(dict.size() >> 8);
  image += dict;
  const float column_major[6] = {1, 4, 2, 5, 3, 6};
  image.append(reinterpret_cast<const char*>(column_major), sizeof(column_major));
  CHECK(parse_npy(image, "f").to_doubles("f") == std::vector<double>{1, 2, 3, 4, 5, 6});
}

TEST_CASE(".npy reader rejects truncated and foreign input", "[io][npy]") {
  const std::vector<double> v(10, 1.0);
  const std::string image = format_npy(v.data(), {10});
  CHECK_THROWS_WITH(parse_npy(image.substr(0, image.size() - 3), "cut.npy"), Catch::Contains("cut.npy: truncated"));
  CHECK_THROWS_WITH(parse_npy(image.substr(0, 20), "short.npy"), Catch::Contains("short.npy: truncated .npy header"));
  CHECK_THROWS_WITH(parse_npy("hello world, not numpy", "x.npy"), Catch::Contains("bad magic"));
  CHECK_THROWS_AS(parse_npy(format_npy_bytes("abc"), "s").to_doubles("s"), avmap::Error);
  CHECK_THROWS_AS(parse_npy(image, "f").to_int64("f"), avmap::Error);
}
