#include "avmap/io/motion.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <matio.h>

#include <charconv>
#include <cstring>
#include <cmath>
#include <limits>
#include <memory>

namespace avmap::io {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// matio reads a truncated MAT v5 file without complaint (short data come
// back as zeros), so check first that every top-level data element fits.
void check_mat_v5(const std::filesystem::path& path) {
  const std::string name = path.string();
  const std::string bytes = read_file(path);
  if (bytes.size() < 128) fail("{}: too short for a MATLAB v5 file ({} bytes)", name, bytes.size());
  if (bytes.compare(126, 2, "IM") != 0) fail("{}: not a little-endian MATLAB v5 file", name);
  auto u32 = [&](std::size_t at) {
    std::uint32_t v;
    std::memcpy(&v, bytes.data() + at, 4);
    return v;
  };
  std::size_t pos = 128;
  while (pos < bytes.size()) {
    if (bytes.size() - pos < 8) fail("{}: truncated (a data element header is cut off at byte {})", name, pos);
    const std::uint32_t type = u32(pos), length = u32(pos + 4);
    if ((type >> 16) != 0) {  // small data element: tag and data in 8 bytes
      pos += 8;
      continue;
    }
    std::size_t next = pos + 8 + length;
    if (type != 15) next = pos + 8 + ((length + 7) / 8) * 8;  // miCOMPRESSED is not padded
    if (pos + 8 + length > bytes.size())
      fail("{}: truncated (a data element of {} bytes at byte {}, but the file ends at {})", name, length, pos, bytes.size());
    pos = next;
  }
}

struct MatFile {
  mat_t* mat = nullptr;
  explicit MatFile(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) fail("{}: no such file", path.string());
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
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) fail("{}: no such file", path.string());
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
