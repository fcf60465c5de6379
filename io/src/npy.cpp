#include "avmap/io/npy.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <zip.h>
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <optional>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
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

// The element count of a shape read from a file, or nothing when the product
// of its dimensions overflows.
std::optional<std::int64_t> checked_count(const std::vector<std::int64_t>& shape) {
  std::int64_t n = 1;
  for (std::int64_t d : shape)
    if (__builtin_mul_overflow(n, d, &n)) return std::nullopt;
  return n;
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

constexpr std::size_t kMaxByteString = std::size_t(256) << 20;

struct ElementType {
  char kind = 0;  // 'f', 'i', 'u', 'b', 'S'
  std::size_t size = 0;
};

ElementType element_type(const std::string& descr, std::string_view where) {
  if (descr.size() < 3 || std::string_view("<>|=").find(descr[0]) == std::string_view::npos)
    fail("{}: unsupported dtype '{}'", where, descr);
  const char order = descr[0];
  ElementType t{descr[1], 0};
  const char* first = descr.data() + 2;
  const char* last = descr.data() + descr.size();
  const auto [end, error] = std::from_chars(first, last, t.size);
  if (error != std::errc() || end != last || t.size == 0)
    fail("{}: unsupported dtype '{}' (the element size is not a number of bytes)", where, descr);
  // A byte string (a header's JSON) may be long, but not beyond what any avmap file holds; its bytes are
  // checked against the file before anything is allocated.
  if (t.kind == 'S' && t.size > kMaxByteString)
    fail("{}: member too large: a byte string of {} bytes (at most {} MiB)", where, t.size, kMaxByteString >> 20);
  if (t.kind != 'S' && t.size > 16) fail("{}: unsupported dtype '{}' (elements of {} bytes)", where, descr, t.size);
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

namespace {

// A .npy image's header: the array without its elements, where they start and how many bytes they take.
struct Header {
  NpyArray array;  // data empty
  std::size_t start = 0;
  std::size_t bytes = 0;
};

// Where a .npy header's dict starts and how long it is, from the image's first 10 or 12 bytes.
std::pair<std::size_t, std::size_t> header_extent(std::string_view bytes, std::string_view where) {
  if (bytes.size() < 10 || bytes.substr(0, kMagic.size()) != kMagic) fail("{}: not a .npy array (bad magic)", where);
  const auto major = static_cast<unsigned char>(bytes[6]);
  std::size_t header_length = 0;
  if (major == 1) return {10, std::size_t(static_cast<unsigned char>(bytes[8])) | std::size_t(static_cast<unsigned char>(bytes[9])) << 8};
  if (major != 2 && major != 3) fail("{}: unsupported .npy version {}", where, major);
  if (bytes.size() < 12) fail("{}: truncated .npy header", where);
  for (int i = 0; i < 4; ++i) header_length |= std::size_t(static_cast<unsigned char>(bytes[8 + i])) << (8 * i);
  return {12, header_length};
}

Header parse_header(std::string_view bytes, std::string_view where) {
  const auto [start, header_length] = header_extent(bytes, where);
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
    std::int64_t v = 0;
    const char* first = shape.data() + p;
    const auto [end, error] = std::from_chars(first, shape.data() + shape.size(), v);
    if (error == std::errc::result_out_of_range) fail("{}: a dimension of shape '({})' is too large", where, shape);
    if (error != std::errc() || end == first) fail("{}: malformed shape '({})'", where, shape);
    if (v < 0) fail("{}: negative dimension in shape", where);
    if (a.shape.size() == 32) fail("{}: more than 32 dimensions in shape", where);
    a.shape.push_back(v);
    p = std::size_t(end - shape.data());
  }
  const ElementType t = element_type(a.descr, where);
  const std::optional<std::int64_t> count = checked_count(a.shape);
  std::int64_t expected_bytes = 0;
  if (!count || __builtin_mul_overflow(*count, std::int64_t(t.size), &expected_bytes))
    fail("{}: shape {} of '{}' claims more elements than can be addressed", where, shape_text(a.shape), a.descr);
  return {std::move(a), start + header_length, std::size_t(expected_bytes)};
}

// Sizes from the header are checked against the bytes there are before anything is allocated.
void check_holds(const Header& h, std::uint64_t image_bytes, std::string_view where) {
  const std::uint64_t payload = image_bytes - std::min<std::uint64_t>(image_bytes, h.start);
  if (payload < h.bytes)
    fail("{}: truncated: {} bytes of data for shape {} of '{}', expected {}", where, payload, shape_text(h.array.shape), h.array.descr,
         h.bytes);
}

}  // namespace

NpyArray parse_npy(std::string_view bytes, std::string_view where) {
  Header h = parse_header(bytes, where);
  check_holds(h, bytes.size(), where);
  h.array.data = std::string(bytes.substr(h.start, h.bytes));
  return std::move(h.array);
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

namespace {

std::uint64_t file_size_of(const std::filesystem::path& path) {
  std::error_code ec;
  const auto size = std::uint64_t(std::filesystem::file_size(path, ec));
  if (ec) fail("{}: cannot read its size: {}", path.string(), ec.message());
  return size;
}

// An .npz archive, open for reading (discarded when done).
struct Archive {
  zip_t* zip = nullptr;
  explicit Archive(const std::string& name) {
    int code = 0;
    zip = zip_open(name.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &code);
    if (!zip) {
      zip_error_t error;
      zip_error_init_with_code(&error, code);
      zip_failure(name, "not a readable .npz archive (truncated or corrupt?)", &error);
    }
  }
  ~Archive() { zip_discard(zip); }
  Archive(const Archive&) = delete;
  Archive& operator=(const Archive&) = delete;
};

// Entry i's statistics, with what it claims checked before anything is allocated: a stored member holds its bytes
// in the file; a compressed one may inflate to at most kMaxInflationRatio times its compressed size (and
// kMaxMemberBytes), which a zip bomb exceeds.
zip_stat_t member_stat(zip_t* archive, zip_uint64_t i, const std::string& name, std::uint64_t file_size) {
  zip_stat_t stat;
  if (zip_stat_index(archive, i, 0, &stat) != 0) zip_failure(name, "cannot read entry", zip_get_error(archive));
  const auto needed = ZIP_STAT_NAME | ZIP_STAT_SIZE | ZIP_STAT_COMP_SIZE | ZIP_STAT_COMP_METHOD | ZIP_STAT_CRC;
  if ((stat.valid & needed) != needed) fail("{}: entry {} has no name, size, CRC or compression method", name, i);
  const std::uint64_t cap = stat.comp_method == ZIP_CM_STORE
                                ? std::min<std::uint64_t>(stat.comp_size, file_size)
                                : std::min<std::uint64_t>(kMaxMemberBytes, std::max<std::uint64_t>(16 << 20, kMaxInflationRatio * stat.comp_size));
  if (stat.size > cap)
    fail("{}: member '{}' claims {} bytes, more than {} can hold ({} bytes {} in a {}-byte file)", name, stat.name, stat.size,
         stat.comp_method == ZIP_CM_STORE ? "its stored data" : "a sound compressed member", stat.comp_size,
         stat.comp_method == ZIP_CM_STORE ? "stored" : "compressed", file_size);
  return stat;
}

// A member read whole (libzip checking its CRC) and parsed.
NpyArray read_member(zip_t* archive, zip_uint64_t i, const zip_stat_t& stat, const std::string& name) {
  std::string member = stat.name;
  zip_file_t* file = zip_fopen_index(archive, i, 0);
  if (!file) zip_failure(name, fmt::format("cannot open member '{}'", member), zip_get_error(archive));
  std::string bytes(std::size_t(stat.size), '\0');
  zip_int64_t got = bytes.empty() ? 0 : zip_fread(file, bytes.data(), bytes.size());
  // Read past the end once more so that libzip verifies the CRC.
  char probe;
  const zip_int64_t extra = got < 0 ? -1 : zip_fread(file, &probe, 1);
  if (got < 0 || extra != 0 || zip_uint64_t(got) != stat.size) {
    const std::string message = got < 0 || extra < 0 ? zip_file_strerror(file)
                                : extra > 0           ? "it holds more than its declared size"
                                                      : fmt::format("{} of its {} bytes could be read", got, stat.size);
    zip_fclose(file);
    fail("{}: member '{}' is corrupt: {}", name, member, message);
  }
  zip_fclose(file);
  if (member.size() > 4 && member.ends_with(".npy")) member.resize(member.size() - 4);
  return parse_npy(bytes, fmt::format("{} [{}]", name, member));
}

}  // namespace

std::map<std::string, NpyArray> read_npz(const std::filesystem::path& path) {
  const std::string name = path.string();
  require_regular_file(path);
  const std::uint64_t file_size = file_size_of(path);
  const Archive archive(name);
  std::map<std::string, NpyArray> arrays;
  const zip_int64_t entries = zip_get_num_entries(archive.zip, 0);
  std::uint64_t total = 0;
  for (zip_int64_t i = 0; i < entries; ++i) {
    const zip_stat_t stat = member_stat(archive.zip, zip_uint64_t(i), name, file_size);
    total += stat.size;
    if (total > kMaxMemberBytes) fail("{}: the members claim more than {} bytes in all", name, kMaxMemberBytes);
    std::string member = stat.name;
    if (member.size() > 4 && member.ends_with(".npy")) member.resize(member.size() - 4);
    arrays.emplace(member, read_member(archive.zip, zip_uint64_t(i), stat, name));
  }
  return arrays;
}

std::optional<NpyArray> read_npz_member(const std::filesystem::path& path, std::string_view member) {
  const std::string name = path.string();
  require_regular_file(path);
  const std::uint64_t file_size = file_size_of(path);
  const Archive archive(name);
  const zip_int64_t index = zip_name_locate(archive.zip, (std::string(member) + ".npy").c_str(), 0);
  if (index < 0) return std::nullopt;
  return read_member(archive.zip, zip_uint64_t(index), member_stat(archive.zip, zip_uint64_t(index), name, file_size), name);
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

// ---- NpyRows ----

// Where NpyRows reads from: a plain file, or a stored member of a zip archive.
struct NpyRows::Source {
  std::string where;
  std::uint64_t bytes = 0;  // the image's
  std::uint32_t crc = 0;    // a member's, of all its bytes
  std::FILE* file = nullptr;
  std::unique_ptr<Archive> archive;
  zip_file_t* member = nullptr;  // of archive
  ~Source() {
    if (member) zip_fclose(member);
    if (file) std::fclose(file);
  }
  // Exactly n bytes at `offset`.
  void read(std::uint64_t offset, std::size_t n, char* out) const {
    if (n == 0) return;
    if (file) {
      if (fseeko(file, off_t(offset), SEEK_SET) != 0 || std::fread(out, 1, n, file) != n)
        fail("{}: cannot read {} bytes at byte {} (truncated?)", where, n, offset);
      return;
    }
    if (zip_fseek(member, zip_int64_t(offset), SEEK_SET) != 0) fail("{}: cannot seek to byte {}: {}", where, offset, zip_file_strerror(member));
    std::size_t done = 0;
    while (done < n) {
      const zip_int64_t got = zip_fread(member, out + done, n - done);
      if (got <= 0) fail("{}: cannot read {} bytes at byte {}: {}", where, n, offset, got < 0 ? zip_file_strerror(member) : "the member ends");
      done += std::size_t(got);
    }
  }
};

NpyRows::NpyRows() = default;
NpyRows::~NpyRows() = default;
NpyRows::NpyRows(NpyRows&&) noexcept = default;
NpyRows& NpyRows::operator=(NpyRows&&) noexcept = default;

std::optional<NpyRows> NpyRows::open(const std::filesystem::path& path, std::string_view member) {
  const std::string name = path.string();
  require_regular_file(path);
  const std::uint64_t file_size = file_size_of(path);
  auto source = std::make_unique<Source>();
  std::uint64_t image_bytes = file_size;
  if (member.empty()) {
    source->where = name;
    source->file = std::fopen(name.c_str(), "rb");
    if (!source->file) fail("{}: cannot open: {}", name, std::strerror(errno));
  } else {
    source->where = fmt::format("{} [{}]", name, member);
    source->archive = std::make_unique<Archive>(name);
    zip_t* zip = source->archive->zip;
    const zip_int64_t index = zip_name_locate(zip, (std::string(member) + ".npy").c_str(), 0);
    if (index < 0) return std::nullopt;
    const zip_stat_t stat = member_stat(zip, zip_uint64_t(index), name, file_size);
    if (stat.comp_method != ZIP_CM_STORE) return std::nullopt;  // compressed: read it whole
    source->crc = stat.crc;
    image_bytes = stat.size;
    source->member = zip_fopen_index(zip, zip_uint64_t(index), 0);
    if (!source->member) zip_failure(name, fmt::format("cannot open member '{}'", member), zip_get_error(zip));
  }
  // The header: its fixed part says how long the rest is (at most kMaxRowHeader).
  constexpr std::size_t kMaxRowHeader = std::size_t(1) << 20;
  std::string head(std::size_t(std::min<std::uint64_t>(image_bytes, 12)), '\0');
  source->read(0, head.size(), head.data());
  const auto [start, length] = header_extent(head, source->where);
  if (length > kMaxRowHeader) fail("{}: a .npy header of {} bytes (at most {})", source->where, length, kMaxRowHeader);
  std::size_t header_bytes = start + length;
  source->bytes = image_bytes;
  header_bytes = std::size_t(std::min<std::uint64_t>(header_bytes, image_bytes));
  head.resize(header_bytes);
  source->read(0, header_bytes, head.data());
  Header h = parse_header(head, source->where);
  check_holds(h, image_bytes, source->where);
  if (h.array.shape.size() != 1 && h.array.shape.size() != 2)
    fail("{}: expected a 2-D (frames, dims) array, found {} dimensions", source->where, h.array.shape.size());
  if (h.array.fortran_order && h.array.shape.size() == 2 && h.array.shape[1] > 1) return std::nullopt;  // columns, not rows: read it whole
  const ElementType t = element_type(h.array.descr, source->where);
  if (t.kind == 'S') fail("{}: dtype '{}' is not numeric", source->where, h.array.descr);
  NpyRows rows;
  rows.source_ = std::move(source);
  rows.descr_ = h.array.descr;
  rows.start_ = h.start;
  rows.element_bytes_ = t.size;
  rows.rows_ = h.array.shape[0];
  rows.cols_ = h.array.shape.size() == 2 ? h.array.shape[1] : 1;
  return rows;
}

void NpyRows::read_rows(std::int64_t first, std::int64_t last, double* out) const {
  if (first < 0 || last > rows_ || first > last) fail("{}: rows [{}, {}) of {}", source_->where, first, last, rows_);
  const ElementType t = element_type(descr_, source_->where);
  const std::uint64_t row_bytes = std::uint64_t(cols_) * element_bytes_;
  const std::uint64_t offset = start_ + std::uint64_t(first) * row_bytes;
  const std::size_t count = std::size_t(last - first) * std::size_t(cols_);
  // Every row of a member: its CRC is checked, over the header, the rows and anything after them.
  const bool check_crc = source_->member && first == 0 && last == rows_;
  uLong crc = crc32(0L, Z_NULL, 0);
  auto add_crc = [&](const char* p, std::size_t n) {
    for (std::size_t done = 0; check_crc && done < n;) {
      const std::size_t step = std::min<std::size_t>(n - done, std::size_t(1) << 30);
      crc = crc32(crc, reinterpret_cast<const Bytef*>(p + done), uInt(step));
      done += step;
    }
  };
  if (check_crc) {
    std::string head(start_, '\0');
    source_->read(0, head.size(), head.data());
    add_crc(head.data(), head.size());
  }
  constexpr std::size_t kChunk = std::size_t(1) << 20;
  if (descr_ == "<f8" || descr_ == "=f8") {
    source_->read(offset, count * 8, reinterpret_cast<char*>(out));
    add_crc(reinterpret_cast<const char*>(out), count * 8);
  } else {  // other dtypes a chunk of rows at a time through a small buffer
    std::string buffer;
    for (std::size_t done = 0; done < count;) {
      const std::size_t n = std::min(count - done, std::max<std::size_t>(1, kChunk / element_bytes_));
      buffer.resize(n * element_bytes_);
      source_->read(offset + done * element_bytes_, buffer.size(), buffer.data());
      add_crc(buffer.data(), buffer.size());
      for (std::size_t i = 0; i < n; ++i) out[done + i] = convert_element<double>(buffer.data() + i * element_bytes_, t, descr_, source_->where);
      done += n;
    }
  }
  if (!check_crc) return;
  std::string tail;
  for (std::uint64_t at = offset + count * element_bytes_; at < source_->bytes;) {
    tail.resize(std::size_t(std::min<std::uint64_t>(kChunk, source_->bytes - at)));
    source_->read(at, tail.size(), tail.data());
    add_crc(tail.data(), tail.size());
    at += tail.size();
  }
  if (std::uint32_t(crc) != source_->crc) fail("{}: the member is corrupt: its CRC does not match its bytes", source_->where);
}

}  // namespace avmap::io
