#include "avmap/io/motion.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <matio.h>
#include <zlib.h>

#include <charconv>
#include <cstring>
#include <cmath>
#include <limits>
#include <memory>

namespace avmap::io {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// matio reads a truncated MAT v5 file without complaint (short data come
// back as zeros), accepts a compressed variable whose zlib stream is corrupt
// or cut short (garbage comes back), and believes the dimensions of an
// array whose data are shorter (it reads past them). So every MAT file is
// first walked here, element by element (MATLAB's "MAT-File Format", 2021,
// ch. 1): each data element must fit in its parent, a compressed element
// must inflate completely (to at most kMaxInflated bytes), and every numeric
// or character array must hold exactly dims × element size bytes.
constexpr std::size_t kMaxInflated = std::size_t(1) << 30;
constexpr int kMaxDepth = 16;

enum MatType : std::uint32_t {
  kMiInt8 = 1, kMiUint8 = 2, kMiInt16 = 3, kMiUint16 = 4, kMiInt32 = 5, kMiUint32 = 6, kMiSingle = 7,
  kMiDouble = 9, kMiInt64 = 12, kMiUint64 = 13, kMiMatrix = 14, kMiCompressed = 15, kMiUtf8 = 16, kMiUtf16 = 17, kMiUtf32 = 18,
};

std::size_t mat_type_size(std::uint32_t type) {
  switch (type) {
    case kMiInt8: case kMiUint8: case kMiUtf8: return 1;
    case kMiInt16: case kMiUint16: case kMiUtf16: return 2;
    case kMiInt32: case kMiUint32: case kMiSingle: case kMiUtf32: return 4;
    case kMiDouble: case kMiInt64: case kMiUint64: return 8;
    default: return 0;
  }
}

class MatChecker {
 public:
  explicit MatChecker(std::string name) : name_(std::move(name)) {}

  // The top level: data elements one after the other from byte 128.
  void check_file(std::string_view bytes) {
    if (bytes.size() < 128) fail("{}: too short for a MATLAB v5 file ({} bytes)", name_, bytes.size());
    if (bytes.substr(126, 2) != "IM") fail("{}: not a little-endian MATLAB v5 file", name_);
    std::size_t pos = 128;
    while (pos < bytes.size()) {
      const Element e = element(bytes, pos, "the file");
      if (e.small || (e.type != kMiMatrix && e.type != kMiCompressed))
        fail("{}: the data element at byte {} is of type {}, not an array or a compressed array", name_, pos, e.type);
      if (e.type == kMiCompressed) {
        const std::string inflated = inflate(e.data, pos);
        std::size_t inner = 0;
        while (inner < inflated.size()) {
          const Element v = element(inflated, inner, "a compressed variable");
          check_variable(v, "a compressed variable");
          inner = v.next;
        }
      } else {
        check_variable(e, "the file");
      }
      pos = e.next;
    }
  }

 private:
  struct Element {
    std::uint32_t type = 0;
    bool small = false;  // tag and data in 8 bytes
    std::string_view data;
    std::size_t next = 0;  // where the next element starts
  };

  static std::uint32_t u32(std::string_view b, std::size_t at) {
    std::uint32_t v;
    std::memcpy(&v, b.data() + at, 4);
    return v;
  }

  Element element(std::string_view b, std::size_t pos, std::string_view where) const {
    if (b.size() - pos < 8) fail("{}: truncated (a data element header in {} is cut off at byte {})", name_, where, pos);
    const std::uint32_t tag = u32(b, pos);
    Element e;
    if ((tag >> 16) != 0) {  // small data element: tag and up to 4 bytes of data in 8 bytes
      const std::size_t length = tag >> 16;
      if (length > 4) fail("{}: a small data element in {} claims {} bytes (at most 4)", name_, where, length);
      e.type = tag & 0xffff;
      e.small = true;
      e.data = b.substr(pos + 4, length);
      e.next = pos + 8;
      return e;
    }
    const std::size_t length = u32(b, pos + 4);
    if (length > b.size() - pos - 8)
      fail("{}: truncated (a data element of {} bytes at byte {} of {}, but only {} bytes follow)", name_, length, pos, where,
           b.size() - pos - 8);
    e.type = tag;
    e.data = b.substr(pos + 8, length);
    // Elements are padded to 8 bytes, except compressed ones (whose padding may be absent at the end).
    const std::size_t padded = tag == kMiCompressed ? length : (length + 7) / 8 * 8;
    e.next = std::min(b.size(), pos + 8 + padded);
    return e;
  }

  // Inflates a compressed element. A stream that ends without zlib's end
  // marker (some writers omit the final block: STEM-E2VA's CXYFIJ07 does)
  // gives what it inflated; whether that holds the whole variable is for the
  // structural check to say. A corrupt stream is an error.
  std::string inflate(std::string_view compressed, std::size_t at) const {
    z_stream z{};
    if (inflateInit(&z) != Z_OK) fail("{}: zlib cannot start", name_);
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data()));
    z.avail_in = uInt(compressed.size());
    std::string out;
    int status = Z_OK;
    while (status == Z_OK) {
      if (out.size() >= kMaxInflated) {
        inflateEnd(&z);
        fail("{}: the compressed variable at byte {} inflates beyond {} bytes", name_, at, kMaxInflated);
      }
      const std::size_t have = out.size();
      out.resize(std::min(kMaxInflated, std::max<std::size_t>(4096, 2 * have)));
      z.next_out = reinterpret_cast<Bytef*>(out.data() + have);
      z.avail_out = uInt(out.size() - have);
      status = ::inflate(&z, Z_NO_FLUSH);
      out.resize(out.size() - z.avail_out);
      if (status == Z_BUF_ERROR && z.avail_in == 0) status = Z_STREAM_END;  // input exhausted: no end marker
    }
    const std::string message = z.msg ? z.msg : "error";
    inflateEnd(&z);
    if (status != Z_STREAM_END) fail("{}: the compressed variable at byte {} is corrupt (zlib: {})", name_, at, message);
    return out;
  }

  // A variable (at the top level or inflated): one array, not empty.
  void check_variable(const Element& v, std::string_view where) const {
    if (v.type != kMiMatrix) fail("{}: {} holds a data element of type {}, not an array", name_, where, v.type);
    if (v.data.empty()) fail("{}: {} is an empty array element", name_, where);
    check_array(v, 0);
  }

  // An array (miMATRIX) element. matio steps from one array to the next by
  // its exact length, where the format (and this walk) pads to 8 bytes: an
  // array whose length is not a multiple of 8 would be read at another place
  // by each, so it is refused (MATLAB writes none).
  void check_array(const Element& a, int depth) const {
    if (a.data.size() % 8 != 0) fail("{}: an array element of {} bytes (not a multiple of 8)", name_, a.data.size());
    check_matrix(a.data, depth);
  }

  // The subelements of an array (miMATRIX) element's data.
  void check_matrix(std::string_view b, int depth) const {
    if (depth > kMaxDepth) fail("{}: arrays nested more than {} deep", name_, kMaxDepth);
    if (b.empty()) return;  // an empty array element (e.g. an empty struct field)
    std::size_t pos = 0;
    const Element flags = element(b, pos, "an array");
    if (flags.type != kMiUint32 || flags.data.size() != 8) fail("{}: an array has malformed array flags", name_);
    const std::uint32_t word = u32(flags.data, 0);
    const int array_class = int(word & 0xff);
    const bool complex = (word & 0x800) != 0;
    pos = flags.next;
    const Element dims = element(b, pos, "an array");
    if (dims.type != kMiInt32 || dims.data.size() < 8 || dims.data.size() % 4 != 0) fail("{}: an array has malformed dimensions", name_);
    std::uint64_t count = 1;
    for (std::size_t i = 0; i < dims.data.size(); i += 4) {
      std::int32_t n;
      std::memcpy(&n, dims.data.data() + i, 4);
      if (n < 0) fail("{}: an array has a negative dimension", name_);
      if (n != 0 && count > (std::uint64_t(1) << 40) / std::uint64_t(n)) fail("{}: an array's dimensions multiply to more than 2^40 elements", name_);
      count *= std::uint64_t(n);
    }
    pos = dims.next;
    const Element array_name = element(b, pos, "an array");
    if (array_name.type != kMiInt8) fail("{}: an array has a malformed name", name_);
    pos = array_name.next;
    auto numeric_part = [&](std::string_view what) {
      const Element part = element(b, pos, "an array");
      const std::size_t size = mat_type_size(part.type);
      if (size == 0) fail("{}: the {} of an array has data type {}", name_, what, part.type);
      if (part.data.size() != count * size)
        fail("{}: an array's dimensions claim {} elements, but its {} holds {} ({} bytes of {}-byte elements)", name_, count, what,
             part.data.size() / size, part.data.size(), size);
      pos = part.next;
    };
    switch (array_class) {
      case 1: {  // cell: count arrays
        for (std::uint64_t i = 0; i < count; ++i) {
          const Element cell = element(b, pos, "a cell array");
          if (cell.type != kMiMatrix) fail("{}: a cell holds a data element of type {}, not an array", name_, cell.type);
          check_array(cell, depth + 1);
          pos = cell.next;
        }
        break;
      }
      case 2: {  // struct: field-name length, names, then count × fields arrays
        // matio reads the field-name length only from a small element and
        // the names only from a full one (as MATLAB writes them); read in
        // the other form, matio would take other bytes for the field count.
        const Element length = element(b, pos, "a struct");
        if (length.type != kMiInt32 || !length.small || length.data.size() != 4)
          fail("{}: a struct has a malformed field-name length", name_);
        std::int32_t width;
        std::memcpy(&width, length.data.data(), 4);
        pos = length.next;
        const Element names = element(b, pos, "a struct");
        if (names.type != kMiInt8 || names.small || width <= 0 || names.data.size() % std::size_t(width) != 0)
          fail("{}: a struct has malformed field names", name_);
        const std::uint64_t fields = names.data.size() / std::size_t(width);
        pos = names.next;
        if (fields != 0 && count > (std::uint64_t(1) << 32) / fields) fail("{}: a struct has too many fields × elements", name_);
        for (std::uint64_t i = 0; i < count * fields; ++i) {
          const Element field = element(b, pos, "a struct");
          if (field.type != kMiMatrix) fail("{}: a struct field holds a data element of type {}, not an array", name_, field.type);
          check_array(field, depth + 1);
          pos = field.next;
        }
        break;
      }
      case 4:  // char
      case 6: case 7: case 8: case 9: case 10: case 11: case 12: case 13: case 14: case 15:  // double … uint64
        numeric_part("real part");
        if (complex) numeric_part("imaginary part");
        break;
      default:
        fail("{}: MATLAB array class {} is not supported (numeric, char, cell and struct arrays are)", name_, array_class);
    }
  }

  std::string name_;
};

void check_mat_v5(const std::filesystem::path& path) { MatChecker(path.string()).check_file(read_file(path)); }

struct MatFile {
  mat_t* mat = nullptr;
  explicit MatFile(const std::filesystem::path& path) {
    require_regular_file(path);
    check_mat_v5(path);
    mat = Mat_Open(path.string().c_str(), MAT_ACC_RDONLY);
    if (!mat) fail("{}: not a readable MATLAB file", path.string());
  }
  ~MatFile() { if (mat) Mat_Close(mat); }
};

using Variable = std::unique_ptr<matvar_t, void (*)(matvar_t*)>;

// A real numeric matrix as rows × cols of doubles (MATLAB stores
// column-major); `integer_scale` multiplies integer classes (e.g. 1/32768
// for 16-bit audio).
RowMatrix numeric_matrix(const matvar_t* v, std::string_view where, std::string_view what, double integer_scale = 1.0) {
  if (!v || v->isComplex || v->rank != 2 || !v->data) fail("{}: {} is not a real numeric matrix", where, what);
  const Eigen::Index rows = Eigen::Index(v->dims[0]), cols = Eigen::Index(v->dims[1]);
  if (rows == 0 || cols == 0) fail("{}: {} is empty", where, what);
  auto convert = [&]<class T>(T, double scale) {
    const Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>> m(static_cast<const T*>(v->data), rows, cols);
    return RowMatrix(m.template cast<double>() * scale);
  };
  switch (v->class_type) {
    case MAT_C_DOUBLE: return convert(double{}, 1.0);
    case MAT_C_SINGLE: return convert(float{}, 1.0);
    case MAT_C_INT16: return convert(std::int16_t{}, integer_scale);
    case MAT_C_INT32: return convert(std::int32_t{}, integer_scale);
    case MAT_C_UINT8: return convert(std::uint8_t{}, integer_scale);
    case MAT_C_INT8: return convert(std::int8_t{}, integer_scale);
    default: break;
  }
  fail("{}: {} is not a real numeric matrix (MATLAB class {})", where, what, int(v->class_type));
}

std::string char_field(matvar_t* s, const char* field, std::size_t index) {
  matvar_t* f = Mat_VarGetStructFieldByName(s, field, index);
  if (!f || f->class_type != MAT_C_CHAR || !f->data) return {};
  const std::size_t n = f->nbytes / std::max<std::size_t>(f->data_size, 1);
  std::string out;
  if (f->data_size == 1) out.assign(static_cast<const char*>(f->data), n);
  else for (std::size_t i = 0; i < n; ++i) out += char(static_cast<const std::uint16_t*>(f->data)[i]);
  return out;
}

// Numbers of a text line (tab/space separated); false on a non-number.
bool numbers(std::string_view line, std::vector<double>& out) {
  out.clear();
  std::size_t p = 0;
  while (p < line.size()) {
    while (p < line.size() && (line[p] == ' ' || line[p] == '\t' || line[p] == '\r' || line[p] == ',')) ++p;
    if (p >= line.size()) break;
    std::size_t e = p;
    while (e < line.size() && line[e] != ' ' && line[e] != '\t' && line[e] != '\r' && line[e] != ',') ++e;
    double v;
    const auto [ptr, ec] = std::from_chars(line.data() + p, line.data() + e, v);
    if (ec != std::errc() || ptr != line.data() + e) return false;
    out.push_back(v);
    p = e;
  }
  return true;
}

// The non-blank lines of `text` from byte `start` on (numbered from
// `first_line`) as rows of numbers, each of `columns` values.
std::vector<std::vector<double>> parse_rows(const std::string& text, std::size_t start, std::size_t first_line,
                                            std::size_t columns, std::string_view name) {
  std::vector<std::vector<double>> rows;
  std::vector<double> row;
  std::size_t line = first_line - 1;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    ++line;
    const std::string_view l(text.data() + start, end - start);
    start = end + 1;
    if (l.find_first_not_of(" \t\r") == std::string_view::npos) continue;
    if (!numbers(l, row)) fail("{}: line {}: not a list of numbers", name, line);
    if (row.size() != columns) fail("{}: line {}: {} values, expected {}", name, line, row.size(), columns);
    rows.push_back(row);
  }
  if (rows.empty()) fail("{}: no frames", name);
  return rows;
}

std::string read_existing(const std::filesystem::path& path) {
  return read_file(path);
}

// Rows of numbers of a whitespace-separated text file, each of `columns` values.
std::vector<std::vector<double>> numeric_rows(const std::filesystem::path& path, std::size_t columns) {
  return parse_rows(read_existing(path), 0, 1, columns, path.string());
}

std::vector<std::string> xy_names(std::initializer_list<const char*> sensors) {
  std::vector<std::string> names;
  for (const char* s : sensors) {
    names.push_back(std::string(s) + "_x");
    names.push_back(std::string(s) + "_y");
  }
  return names;
}

}  // namespace

Eigen::Index Motion::channel(std::string_view name, std::string_view where) const {
  for (std::size_t i = 0; i < channels.size(); ++i)
    if (channels[i] == name) return Eigen::Index(i);
  fail("{}: no channel '{}'", where, name);
}

Motion read_stem_e2va(const std::filesystem::path& path) {
  const std::string name = path.string();
  MatFile file(path);
  Variable v(Mat_VarReadNext(file.mat), &Mat_VarFree);
  if (!v) fail("{}: the MATLAB file holds no variable", name);
  Motion m;
  if (v->class_type != MAT_C_DOUBLE) fail("{}: variable '{}' is not a double matrix", name, v->name ? v->name : "?");
  m.samples = numeric_matrix(v.get(), name, fmt::format("variable '{}'", v->name ? v->name : "?"));
  if (m.samples.cols() != 42) fail("{}: {} columns, expected 42 (7 sensors × 6)", name, m.samples.cols());
  m.rate = 250.0;
  for (const char* s : {"UL", "LL", "LC", "RC", "TR", "TM", "TT"})
    for (const char* c : {"x", "y", "z", "phi", "theta", "rms"}) m.channels.push_back(std::string(s) + "_" + c);
  fill_missing(m, name);
  return m;
}

Motion read_mview(const std::filesystem::path& path, Audio* audio) {
  const std::string name = path.string();
  MatFile file(path);
  Variable v(Mat_VarReadNext(file.mat), &Mat_VarFree);
  if (!v || v->class_type != MAT_C_STRUCT) fail("{}: expected an MVIEW struct array", name);
  const std::size_t count = std::size_t(v->dims[0]) * std::size_t(v->dims[1]);
  Motion m;
  std::vector<RowMatrix> parts;
  for (std::size_t i = 0; i < count; ++i) {
    const std::string sensor = char_field(v.get(), "NAME", i);
    const RowMatrix signal =
        numeric_matrix(Mat_VarGetStructFieldByName(v.get(), "SIGNAL", i), name, "SIGNAL of " + sensor, 1.0 / 32768.0);
    const RowMatrix rate = numeric_matrix(Mat_VarGetStructFieldByName(v.get(), "SRATE", i), name, "SRATE of " + sensor);
    if (sensor == "AUDIO") {
      if (audio) {
        audio->sample_rate = rate(0, 0);
        audio->samples.assign(signal.data(), signal.data() + signal.size());
      }
      continue;
    }
    if (m.rate == 0.0) m.rate = rate(0, 0);
    if (rate(0, 0) != m.rate) fail("{}: sensor {} at {} Hz, others at {} Hz", name, sensor, rate(0, 0), m.rate);
    if (!parts.empty() && signal.rows() != parts.front().rows())
      fail("{}: sensor {} has {} samples, others {}", name, sensor, signal.rows(), parts.front().rows());
    for (Eigen::Index c = 0; c < signal.cols(); ++c)
      m.channels.push_back(sensor + "_" + (c < 3 ? std::string(1, "xyz"[c]) : std::to_string(c)));
    parts.push_back(signal);
  }
  if (parts.empty()) fail("{}: no motion sensors", name);
  Eigen::Index cols = 0;
  for (const auto& p : parts) cols += p.cols();
  m.samples.resize(parts.front().rows(), cols);
  Eigen::Index c = 0;
  for (const auto& p : parts) m.samples.middleCols(c, p.cols()) = p, c += p.cols();
  fill_missing(m, name);
  return m;
}

Motion read_mocha_ema(const std::filesystem::path& path) {
  const auto rows = numeric_rows(path, 22);
  // MOCHAread.m's column order (1-based) for LI UL LL TT TB TD V UI BN, x then y.
  constexpr int kColumns[] = {4, 9, 5, 10, 6, 11, 7, 12, 13, 18, 14, 19, 15, 20, 3, 8, 17, 22};
  Motion m;
  m.rate = 500.0;
  m.channels = xy_names({"LI", "UL", "LL", "TT", "TB", "TD", "V", "UI", "BN"});
  m.samples.resize(Eigen::Index(rows.size()), 18);
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (int c = 0; c < 18; ++c) m.samples(Eigen::Index(r), c) = rows[r][std::size_t(kColumns[c] - 1)] / 100.0;
  if (rows.size() > 1 && std::abs(rows[1][0] - rows[0][0] - 0.002) > 1e-6)
    fail("{}: time step {} s, expected 0.002 (500 Hz)", path.string(), rows[1][0] - rows[0][0]);
  fill_missing(m, path.string());
  return m;
}

Motion read_xrmb(const std::filesystem::path& path) {
  const auto rows = numeric_rows(path, 17);
  Motion m;
  m.channels = xy_names({"UL", "LL", "T1", "T2", "T3", "T4", "MNI", "MNM"});
  m.samples.resize(Eigen::Index(rows.size()), 16);
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (int c = 0; c < 16; ++c) {
      const double v = rows[r][std::size_t(c + 1)];
      m.samples(Eigen::Index(r), c) = v == 1000000.0 ? kNaN : v / 1000.0;  // µm → mm
    }
  const double step = rows.size() > 1 ? (rows[1][0] - rows[0][0]) * 1e-6 : 1.0 / 145.6;
  if (!(step > 0.0)) fail("{}: time does not increase", path.string());
  m.rate = 1.0 / step;
  fill_missing(m, path.string());
  return m;
}

Motion read_marker_csv(const std::filesystem::path& path, double rate) {
  const std::string name = path.string();
  if (!(rate > 0.0)) fail("{}: the marker rate must be positive", name);
  const std::string text = read_existing(path);
  const std::size_t first_end = text.find('\n');
  const std::string header = text.substr(0, first_end);
  Motion m;
  m.rate = rate;
  std::size_t p = 0;
  while (p <= header.size()) {
    std::size_t e = header.find(',', p);
    if (e == std::string::npos) e = header.size();
    std::string field = header.substr(p, e - p);
    while (!field.empty() && (field.back() == '\r' || field.back() == ' ')) field.pop_back();
    m.channels.push_back(field);
    p = e + 1;
  }
  const auto rows = parse_rows(text, first_end == std::string::npos ? text.size() : first_end + 1, 2, m.channels.size(), name);
  const auto frames = Eigen::Index(rows.size());
  std::vector<double> values;
  for (const auto& r : rows) values.insert(values.end(), r.begin(), r.end());
  m.samples = Eigen::Map<const RowMatrix>(values.data(), frames, Eigen::Index(m.channels.size()));
  fill_missing(m, name);
  return m;
}

void fill_missing(Motion& m, std::string_view where, double max_missing) {
  const Eigen::Index n = m.samples.rows();
  for (Eigen::Index c = 0; c < m.samples.cols(); ++c) {
    auto x = m.samples.col(c);
    Eigen::Index missing = 0;
    for (Eigen::Index t = 0; t < n; ++t) missing += !std::isfinite(x(t));
    if (missing == 0) continue;
    if (double(missing) > max_missing * double(n))
      fail("{}: channel {} is missing in {} of {} samples", where, m.channels[std::size_t(c)], missing, n);
    m.interpolated += missing;
    Eigen::Index previous = -1;
    for (Eigen::Index t = 0; t <= n; ++t) {
      if (t < n && !std::isfinite(x(t))) continue;
      for (Eigen::Index u = previous + 1; u < t; ++u) {
        if (previous < 0) x(u) = x(t);
        else if (t == n) x(u) = x(previous);
        else x(u) = x(previous) + (x(t) - x(previous)) * double(u - previous) / double(t - previous);
      }
      previous = t;
    }
  }
}

Motion resample_motion(const Motion& m, double rate, Eigen::Index frames) {
  if (!(rate > 0.0) || frames < 1) fail("resample_motion: rate and frame count must be positive");
  Motion out;
  out.rate = rate;
  out.channels = m.channels;
  out.samples.resize(frames, m.samples.cols());
  const Eigen::Index last = m.samples.rows() - 1;
  for (Eigen::Index k = 0; k < frames; ++k) {
    const double position = std::min(double(k) / rate * m.rate, double(last));
    const auto i = Eigen::Index(std::floor(position));
    const double w = position - double(i);
    out.samples.row(k) = i >= last ? m.samples.row(last) : ((1.0 - w) * m.samples.row(i) + w * m.samples.row(i + 1)).eval();
  }
  return out;
}

}  // namespace avmap::io
