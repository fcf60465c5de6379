// Results moved between the ranks of an MPI job as bytes (Processes::allgather,
// share_items):
// sizes, strings and matrices appended to a string, and read back with every
// length checked against what the message holds.
#pragma once

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/linalg.hpp"

#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

namespace avmap::pipeline::detail {

inline void put(std::string& out, const void* data, std::size_t n) { out.append(static_cast<const char*>(data), n); }
inline void put_size(std::string& out, std::uint64_t v) { put(out, &v, sizeof v); }
inline void put_string(std::string& out, const std::string& s) { put_size(out, s.size()), out += s; }
inline void put_matrix(std::string& out, const RowMatrix& m) {
  put_size(out, std::uint64_t(m.rows())), put_size(out, std::uint64_t(m.cols()));
  put(out, m.data(), sizeof(double) * std::size_t(m.size()));
}
// A run of plain values (doubles, int32 states …): its count, then the values.
template <class T>
void put_values(std::string& out, std::span<const T> v) {
  static_assert(std::is_trivially_copyable_v<T>);
  put_size(out, v.size());
  put(out, v.data(), sizeof(T) * v.size());
}

// `what` names the exchange in the error a short message gives ("dataset exchange: …").
struct ByteReader {
  const std::string& in;
  const char* what;
  std::size_t at = 0;
  [[noreturn]] void short_message() const { fail("{}: a message is shorter than it says", what); }
  void get(void* data, std::size_t n) {
    if (n > in.size() - at) short_message();
    std::memcpy(data, in.data() + at, n);
    at += n;
  }
  std::uint64_t size() {
    std::uint64_t v;
    get(&v, sizeof v);
    return v;
  }
  std::string string() {
    const std::uint64_t n = size();
    if (n > in.size() - at) short_message();
    std::string s = in.substr(at, n);
    at += n;
    return s;
  }
  RowMatrix matrix() {
    const std::uint64_t rows = size(), cols = size();
    if (cols != 0 && rows > (in.size() - at) / 8 / cols) short_message();
    RowMatrix m(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
    get(m.data(), sizeof(double) * std::size_t(m.size()));
    return m;
  }
  template <class T>
  std::vector<T> values() {
    const std::uint64_t n = size();
    if (n > (in.size() - at) / sizeof(T)) short_message();
    std::vector<T> v(n);
    get(v.data(), sizeof(T) * v.size());
    return v;
  }
};

}  // namespace avmap::pipeline::detail
