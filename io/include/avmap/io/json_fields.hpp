// Checked reads of the JSON headers of avmap's files (nlohmann-json): an
// integer out of its range, a fraction where an integer belongs, a number
// that is not finite or a member of the wrong type is an error naming the
// file and the member, never a value wrapped to 32 bits.
#pragma once

#include "avmap/kernels/error.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

namespace avmap::io {

// j[key], an integer in [lo, hi].
inline std::int64_t integer_field(const nlohmann::json& j, std::string_view key, std::string_view where, std::int64_t lo,
                                  std::int64_t hi) {
  const std::string name(key);
  if (!j.is_object() || !j.contains(name)) fail("{}: the header has no \"{}\"", where, name);
  const nlohmann::json& v = j.at(name);
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    if (u > std::uint64_t(hi)) fail("{}: \"{}\" = {} is out of range ({} to {})", where, name, u, lo, hi);
    return std::int64_t(u);
  }
  if (!v.is_number_integer()) fail("{}: \"{}\" must be an integer, got {}", where, name, v.dump());
  const std::int64_t i = v.get<std::int64_t>();
  if (i < lo || i > hi) fail("{}: \"{}\" = {} is out of range ({} to {})", where, name, i, lo, hi);
  return i;
}

inline int int_field(const nlohmann::json& j, std::string_view key, std::string_view where, int lo, int hi) {
  return int(integer_field(j, key, where, lo, hi));
}

// j[key], a finite number (an integer is one too).
inline double number_field(const nlohmann::json& j, std::string_view key, std::string_view where) {
  const std::string name(key);
  if (!j.is_object() || !j.contains(name)) fail("{}: the header has no \"{}\"", where, name);
  const nlohmann::json& v = j.at(name);
  if (!v.is_number()) fail("{}: \"{}\" must be a number, got {}", where, name, v.dump());
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail("{}: \"{}\" = {} is not finite", where, name, d);
  return d;
}

}  // namespace avmap::io
