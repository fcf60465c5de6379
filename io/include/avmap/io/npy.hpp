// NumPy .npy arrays (format version 1.0/2.0/3.0, little-endian, C or
// Fortran order) and .npz archives of them, read and written without numpy,
// so that every avmap file is one np.load() away in Python.
// Format: numpy.lib.format, NEP 1 ("A simple file format for NumPy arrays").
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::io {

struct NpyArray {
  std::string descr;                // e.g. "<f8", "<i8", "|S17"
  std::vector<std::int64_t> shape;  // () for a scalar
  bool fortran_order = false;
  std::string data;                 // raw element bytes

  std::int64_t element_count() const noexcept;
  // Elements converted to double / int64 in C (row-major) order. Accepts
  // float32/64, signed and unsigned integers and bool; throws avmap::Error
  // naming `where` for anything else.
  std::vector<double> to_doubles(std::string_view where) const;
  std::vector<std::int64_t> to_int64(std::string_view where) const;
  // The bytes of a |S<n> scalar (e.g. an embedded JSON header).
  std::string to_bytes_string(std::string_view where) const;
};

// Parses one .npy image; `where` names its source in error messages.
NpyArray parse_npy(std::string_view bytes, std::string_view where);

// Serialises C-order arrays.
std::string format_npy(const double* values, const std::vector<std::int64_t>& shape);
std::string format_npy(const std::int64_t* values, const std::vector<std::int64_t>& shape);
std::string format_npy_bytes(std::string_view bytes);  // a |S<n> scalar

NpyArray read_npy(const std::filesystem::path& path);
void write_npy(const std::filesystem::path& path, const std::string& image);

// .npz: a zip archive of <name>.npy members (written stored, not
// compressed; numpy's savez_compressed deflated members are read too).
// read_npz checks every member's CRC and, before allocating, what each
// member claims: a stored member's size against the file, a compressed one's
// against kMaxInflationRatio × its compressed size and kMaxMemberBytes (a zip
// bomb is refused, not inflated); names are returned without ".npy".
inline constexpr std::uint64_t kMaxMemberBytes = std::uint64_t(16) << 30;
inline constexpr std::uint64_t kMaxInflationRatio = 64;
std::map<std::string, NpyArray> read_npz(const std::filesystem::path& path);
void write_npz(const std::filesystem::path& path, const std::vector<std::pair<std::string, std::string>>& members);

}  // namespace avmap::io
