#include "avmap/io/npy.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <zip.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <numeric>

namespace avmap::io {
namespace {

static_assert(std::endian::native == std::endian::little, "avmap's .npy code assumes a little-endian host");

constexpr std::string_view kMagic = "\x93NUMPY";

std::string shape_text(const std::vector<std::int64_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) s += fmt::format("{}{}", shape[i], shape.size() == 1 ? "," : (i + 1 < shape.size() ? ", " : ""));
  return s + ")";
}

std::string header(std::string_view descr, const std::vector<std::int64_t>& shape) {
  std::string dict = fmt::format("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}", descr, shape_text(shape));
  // Pad so that magic + version + length + header is a multiple of 64.
  const std::size_t unpadded = kMagic.size() + 2 + 2 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict += '\n';
  std::string out(kMagic);
  out += char(1);
  out += char(0);
  const auto length = static_cast<std::uint16_t>(dict.size());
  out += char(length & 0xff);
  out += char(length >> 8);
  return out + dict;
}

std::int64_t count_of(const std::vector<std::int64_t>& shape) {
  return std::accumulate(shape.begin(), shape.end(), std::int64_t{1}, std::multiplies<>());
}

// Value of key `key` in the header dict, as raw text up to the next
// top-level comma (tuples kept whole).
std::string dict_value(std::string_view dict, std::string_view key, std::string_view where) {
  const std::string quoted = fmt::format("'{}'", key);
  auto pos = dict.find(quoted);
  if (pos == std::string_view::npos) fail("{}: .npy header has no '{}'", where, key);
  pos = dict.find(':', pos + quoted.size());
  if (pos == std::string_view::npos) fail("{}: malformed .npy header", where);
  ++pos;
  while (pos < dict.size() && dict[pos] == ' ') ++pos;
  std::size_t end = pos;
  int depth = 0;
  while (end < dict.size()) {
    const char c = dict[end];
    if (c == '(') ++depth;
    if (c == ')') --depth;
    if ((c == ',' || c == '}') && depth == 0) break;
    ++end;
  }
  return std::string(dict.substr(pos, end - pos));
}

struct ElementType {
  char kind = 0;  // 'f', 'i', 'u', 'b', 'S'
  std::size_t size = 0;
};

ElementType element_type(const std::string& descr, std::string_view where) {
  if (descr.size() < 3) fail("{}: unsupported dtype '{}'", where, descr);
  const char order = descr[0];
  ElementType t{descr[1], std::size_t(std::stoul(descr.substr(2)))};
  if (order == '>' && t.size > 1) fail("{}: big-endian dtype '{}' is not supported", where, descr);
  if (std::string_view("fiubS").find(t.kind) == std::string_view::npos) fail("{}: unsupported dtype '{}'", where, descr);
  return t;
}

template <class Out>
Out convert_element(const char* p, const ElementType& t, const std::string& descr, std::string_view where) {
  auto load = [p]<class T>(T) {
    T v;
    std::memcpy(&v, p, sizeof(T));
    return static_cast<Out>(v);
  };
  switch (t.kind) {
    case 'f':
      if (t.size == 8) return load(double{});
      if (t.size == 4) return load(float{});
      break;
    case 'i':
      if (t.size == 8) return load(std::int64_t{});
      if (t.size == 4) return load(std::int32_t{});
      if (t.size == 2) return load(std::int16_t{});
      if (t.size == 1) return load(std::int8_t{});
      break;
    case 'u':
      if (t.size == 8) return load(std::uint64_t{});
      if (t.size == 4) return load(std::uint32_t{});
      if (t.size == 2) return load(std::uint16_t{});
      if (t.size == 1) return load(std::uint8_t{});
      break;
    case 'b':
      if (t.size == 1) return load(std::uint8_t{});
      break;
  }
  fail("{}: dtype '{}' is not numeric", where, descr);
}

template <class Out>
std::vector<Out> convert(const NpyArray& a, std::string_view where) {
  const ElementType t = element_type(a.descr, where);
  const std::int64_t n = a.element_count();
  std::vector<Out> out(static_cast<std::size_t>(n));
  std::vector<std::int64_t> index(a.shape.size(), 0);
  for (std::int64_t i = 0; i < n; ++i) {
    std::int64_t source = i;
    if (a.fortran_order && a.shape.size() > 1) {
      // C-order index i → multi-index → Fortran-order offset.
      std::int64_t rest = i;
      for (std::size_t dim = a.shape.size(); dim-- > 0;) {
        index[dim] = rest % a.shape[dim];
        rest /= a.shape[dim];
      }
      source = 0;
      for (std::size_t dim = a.shape.size(); dim-- > 0;) source = source * a.shape[dim] + index[dim];
    }
    out[std::size_t(i)] = convert_element<Out>(a.data.data() + std::size_t(source) * t.size, t, a.descr, where);
  }
  return out;
}

[[noreturn]] void zip_failure(std::string_view path, std::string_view what, zip_error_t* error) {
  const std::string message = zip_error_strerror(error);
  zip_error_fini(error);
  fail("{}: {}: {}", path, what, message);
}

}  // namespace

std::int64_t NpyArray::element_count() const noexcept { return count_of(shape); }

std::vector<double> NpyArray::to_doubles(std::string_view where) const { return convert<double>(*this, where); }
std::vector<std::int64_t> NpyArray::to_int64(std::string_view where) const {
  const ElementType t = element_type(descr, where);
  if (t.kind == 'f') fail("{}: expected integers, found dtype '{}'", where, descr);
  return convert<std::int64_t>(*this, where);
}

std::string NpyArray::to_bytes_string(std::string_view where) const {
  if (descr.size() < 2 || descr[1] != 'S') fail("{}: expected a byte string, found dtype '{}'", where, descr);
  std::string s = data;
  s.erase(std::find(s.begin(), s.end(), '\0'), s.end());
  return s;
}

NpyArray parse_npy(std::string_view bytes, std::string_view where) {
  if (bytes.size() < 10 || bytes.substr(0, kMagic.size()) != kMagic) fail("{}: not a .npy array (bad magic)", where);
  const auto major = static_cast<unsigned char>(bytes[6]);
  std::size_t header_length = 0;
  std::size_t start = 0;
  if (major == 1) {
    header_length = std::size_t(static_cast<unsigned char>(bytes[8])) | std::size_t(static_cast<unsigned char>(bytes[9])) << 8;
    start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) fail("{}: truncated .npy header", where);
    for (int i = 0; i < 4; ++i) header_length |= std::size_t(static_cast<unsigned char>(bytes[8 + i])) << (8 * i);
    start = 12;
  } else {
    fail("{}: unsupported .npy version {}", where, major);
  }
  if (bytes.size() < start + header_length) fail("{}: truncated .npy header", where);
  const std::string_view dict = bytes.substr(start, header_length);
  NpyArray a;
  std::string descr = dict_value(dict, "descr", where);
  if (descr.size() < 2 || descr.front() != '\'' || descr.back() != '\'') fail("{}: unsupported dtype {}", where, descr);
  a.descr = descr.substr(1, descr.size() - 2);
  const std::string order = dict_value(dict, "fortran_order", where);
  if (order != "True" && order != "False") fail("{}: malformed fortran_order '{}'", where, order);
  a.fortran_order = order == "True";
  std::string shape = dict_value(dict, "shape", where);
  if (shape.size() < 2 || shape.front() != '(' || shape.back() != ')') fail("{}: malformed shape '{}'", where, shape);
  shape = shape.substr(1, shape.size() - 2);
  std::size_t p = 0;
  while (p < shape.size()) {
    while (p < shape.size() && (shape[p] == ' ' || shape[p] == ',')) ++p;
    if (p >= shape.size()) break;
    std::size_t used = 0;
    long long v = 0;
    try {
      v = std::stoll(shape.substr(p), &used);
    } catch (const std::exception&) {
      fail("{}: malformed shape '({})'", where, shape);
    }
    if (v < 0) fail("{}: negative dimension in shape", where);
    a.shape.push_back(v);
    p += used;
  }
  const ElementType t = element_type(a.descr, where);
  const std::size_t expected = std::size_t(a.element_count()) * t.size;
  const std::string_view payload = bytes.substr(start + header_length);
  if (payload.size() < expected)
    fail("{}: truncated: {} bytes of data for shape {} of '{}', expected {}", where, payload.size(), shape_text(a.shape),
         a.descr, expected);
  a.data = std::string(payload.substr(0, expected));
  return a;
}

std::string format_npy(const double* values, const std::vector<std::int64_t>& shape) {
  return header("<f8", shape) + std::string(reinterpret_cast<const char*>(values), std::size_t(count_of(shape)) * 8);
}

std::string format_npy(const std::int64_t* values, const std::vector<std::int64_t>& shape) {
  return header("<i8", shape) + std::string(reinterpret_cast<const char*>(values), std::size_t(count_of(shape)) * 8);
}

std::string format_npy_bytes(std::string_view bytes) {
  return header(fmt::format("|S{}", std::max<std::size_t>(bytes.size(), 1)), {}) +
         (bytes.empty() ? std::string(1, '\0') : std::string(bytes));
}

NpyArray read_npy(const std::filesystem::path& path) { return parse_npy(read_file(path), path.string()); }

void write_npy(const std::filesystem::path& path, const std::string& image) { write_file_atomically(path, image); }

std::map<std::string, NpyArray> read_npz(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) fail("{}: no such file", name);
  int code = 0;
  zip_t* archive = zip_open(name.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &code);
  if (!archive) {
    zip_error_t error;
    zip_error_init_with_code(&error, code);
    zip_failure(name, "not a readable .npz archive (truncated or corrupt?)", &error);
  }
  std::map<std::string, NpyArray> arrays;
  try {
    const zip_int64_t entries = zip_get_num_entries(archive, 0);
    for (zip_int64_t i = 0; i < entries; ++i) {
      zip_stat_t stat;
      if (zip_stat_index(archive, zip_uint64_t(i), 0, &stat) != 0) zip_failure(name, "cannot read entry", zip_get_error(archive));
      std::string member = stat.name;
      zip_file_t* file = zip_fopen_index(archive, zip_uint64_t(i), 0);
      if (!file) zip_failure(name, fmt::format("cannot open member '{}'", member), zip_get_error(archive));
      std::string bytes(std::size_t(stat.size), '\0');
      zip_int64_t got = bytes.empty() ? 0 : zip_fread(file, bytes.data(), bytes.size());
      // Read past the end once more so that libzip verifies the CRC.
      char probe;
      const zip_int64_t extra = got < 0 ? -1 : zip_fread(file, &probe, 1);
      if (got < 0 || extra < 0 || zip_uint64_t(got) != stat.size) {
        const std::string message = zip_file_strerror(file);
        zip_fclose(file);
        fail("{}: member '{}' is corrupt: {}", name, member, message);
      }
      zip_fclose(file);
      if (member.size() > 4 && member.ends_with(".npy")) member.resize(member.size() - 4);
      arrays.emplace(member, parse_npy(bytes, fmt::format("{} [{}]", name, member)));
    }
  } catch (...) {
    zip_discard(archive);
    throw;
  }
  zip_discard(archive);
  return arrays;
}

void write_npz(const std::filesystem::path& path, const std::vector<std::pair<std::string, std::string>>& members) {
  const std::string name = path.string();
  write_atomically_with(path, [&](const std::filesystem::path& temporary) {
    int code = 0;
    zip_t* archive = zip_open(temporary.string().c_str(), ZIP_CREATE | ZIP_TRUNCATE, &code);
    if (!archive) {
      zip_error_t error;
      zip_error_init_with_code(&error, code);
      zip_failure(name, "cannot create archive", &error);
    }
    for (const auto& [member, image] : members) {
      zip_source_t* source = zip_source_buffer(archive, image.data(), image.size(), 0);
      const zip_int64_t index = source ? zip_file_add(archive, (member + ".npy").c_str(), source, ZIP_FL_OVERWRITE) : -1;
      if (index < 0) {
        if (source) zip_source_free(source);
        zip_error_t* error = zip_get_error(archive);
        const std::string message = zip_error_strerror(error);
        zip_discard(archive);
        fail("{}: cannot add '{}': {}", name, member, message);
      }
      zip_set_file_compression(archive, zip_uint64_t(index), ZIP_CM_STORE, 0);
    }
    if (zip_close(archive) != 0) {
      const std::string message = zip_error_strerror(zip_get_error(archive));
      zip_discard(archive);
      fail("{}: cannot write archive: {}", name, message);
    }
  });
}

}  // namespace avmap::io
