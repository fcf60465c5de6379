// NumPy .npy arrays (format version 1.0/2.0/3.0, little-endian, C or
// Fortran order) and .npz archives of them, read and written without numpy,
// so that every avmap file is one np.load() away in Python.
// Format: numpy.lib.format, NEP 1 ("A simple file format for NumPy arrays").
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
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
// One member (its name without ".npy"), read and checked as read_npz does; nothing if the archive has none.
std::optional<NpyArray> read_npz_member(const std::filesystem::path& path, std::string_view member);

// A 2-D (or 1-D: one column) numeric array of a .npy file, or of a stored
// member of an .npz, read a range of rows at a time: open() reads the header
// and checks it against the bytes the file holds, read_rows() seeks to the
// rows asked for and reads only them, as doubles. So a process holds only
// its rows of a file larger than its memory. Only C-order arrays are read
// by rows: open() gives nothing for a Fortran-order array, a compressed
// member or an absent one (read those whole). A member's CRC covers all of
// it, so it is checked only when every row is read (a part is checked
// where it is used, e.g. finite in a SequenceSet).
class NpyRows {
 public:
  // `member`: the .npz member's name without ".npy"; empty for a .npy file.
  static std::optional<NpyRows> open(const std::filesystem::path& path, std::string_view member = {});
  NpyRows(NpyRows&&) noexcept;
  NpyRows& operator=(NpyRows&&) noexcept;
  ~NpyRows();

  std::int64_t rows() const noexcept { return rows_; }
  std::int64_t cols() const noexcept { return cols_; }
  // Rows [first, last) in C order into out: (last − first) × cols doubles.
  void read_rows(std::int64_t first, std::int64_t last, double* out) const;

 private:
  NpyRows();
  struct Source;
  std::unique_ptr<Source> source_;
  std::string descr_;
  std::uint64_t start_ = 0;
  std::size_t element_bytes_ = 0;
  std::int64_t rows_ = 0, cols_ = 0;
};
void write_npz(const std::filesystem::path& path, const std::vector<std::pair<std::string, std::string>>& members);

}  // namespace avmap::io
