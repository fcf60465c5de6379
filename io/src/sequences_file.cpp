#include "avmap/io/sequences_file.hpp"

#include "avmap/io/files.hpp"
#include "avmap/io/npy.hpp"
#include "avmap/kernels/error.hpp"

#include <charconv>
#include <cmath>

namespace avmap::io {
namespace {

bool is_separator(char c) { return c == ',' || c == ';' || c == ' ' || c == '\t' || c == '\r'; }

// Parses the numbers of one text line; false if a field is not a number.
bool parse_numbers(std::string_view line, std::vector<double>& out) {
  out.clear();
  std::size_t p = 0;
  while (p < line.size()) {
    while (p < line.size() && is_separator(line[p])) ++p;
    if (p >= line.size()) break;
    std::size_t end = p;
    while (end < line.size() && !is_separator(line[end])) ++end;
    double v = 0.0;
    const char* first = line.data() + p;
    if (*first == '+') ++first;
    const auto [ptr, ec] = std::from_chars(first, line.data() + end, v);
    if (ec != std::errc() || ptr != line.data() + end) return false;
    out.push_back(v);
    p = end;
  }
  return true;
}

struct Text {
  RowMatrix frames;
  std::vector<Eigen::Index> blocks;
};

Text read_text(const std::filesystem::path& path) {
  const std::string name = path.string();
  const std::string contents = read_file(path);
  std::vector<double> values, row;
  std::vector<Eigen::Index> blocks;
  Eigen::Index columns = -1, rows = 0, current = 0;
  std::size_t line_number = 0, start = 0;
  bool seen_data = false;
  while (start <= contents.size()) {
    std::size_t end = contents.find('\n', start);
    if (end == std::string::npos) end = contents.size();
    std::string_view line(contents.data() + start, end - start);
    ++line_number;
    start = end + 1;
    bool comment_only = false;
    if (const auto hash = line.find('#'); hash != std::string_view::npos) {
      line = line.substr(0, hash);
      comment_only = true;
    }
    bool blank = true;
    for (char c : line) blank = blank && is_separator(c);
    if (blank && comment_only) {
      if (end == contents.size()) break;
      continue;
    }
    if (blank) {
      if (current > 0) blocks.push_back(current);
      current = 0;
      if (end == contents.size()) break;
      continue;
    }
    if (!parse_numbers(line, row)) {
      if (!seen_data && line_number == 1) continue;  // header line
      fail("{}: line {}: not a list of numbers", name, line_number);
    }
    seen_data = true;
    if (columns < 0) columns = Eigen::Index(row.size());
    if (Eigen::Index(row.size()) != columns)
      fail("{}: line {}: {} values, expected {} as on the first data line", name, line_number, row.size(), columns);
    values.insert(values.end(), row.begin(), row.end());
    ++rows;
    ++current;
    if (end == contents.size()) break;
  }
  if (current > 0) blocks.push_back(current);
  if (rows == 0) fail("{}: no frames", name);
  Text text;
  text.frames = Eigen::Map<const RowMatrix>(values.data(), rows, columns);
  text.blocks = std::move(blocks);
  return text;
}

// A length from a lengths file or member: a positive integer of at most 2^53 (every integer up to it is exact in a double).
Eigen::Index checked_length(std::int64_t v, std::string_view where) {
  if (v < 1 || v > (std::int64_t(1) << 53)) fail("{}: length {} is not a positive integer of at most 2^53", where, v);
  return Eigen::Index(v);
}

std::vector<Eigen::Index> read_lengths(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::vector<Eigen::Index> lengths;
  if (path.extension() == ".npy") {
    for (auto v : read_npy(path).to_int64(name)) lengths.push_back(checked_length(v, name));
  } else {
    const Text text = read_text(path);
    for (Eigen::Index i = 0; i < text.frames.size(); ++i) {
      const double v = text.frames.data()[i];
      // 2^53: every integer up to it is exact in a double, and the conversion is defined.
      if (!(v >= 1.0 && v <= 9007199254740992.0)) fail("{}: length {} is not a positive integer of at most 2^53", name, v);
      if (v != std::floor(v)) fail("{}: length {} is not an integer", name, v);
      lengths.push_back(Eigen::Index(v));
    }
  }
  if (lengths.empty()) fail("{}: no lengths", name);
  return lengths;
}

RowMatrix frames_from_npy(const NpyArray& a, std::string_view where) {
  if (a.shape.size() != 1 && a.shape.size() != 2)
    fail("{}: expected a 2-D (frames, dims) array, found {} dimensions", where, a.shape.size());
  const Eigen::Index rows = a.shape[0];
  const Eigen::Index cols = a.shape.size() == 2 ? a.shape[1] : 1;
  if (rows == 0 || cols == 0) fail("{}: the array is empty", where);
  const std::vector<double> v = a.to_doubles(where);
  return Eigen::Map<const RowMatrix>(v.data(), rows, cols);
}

// The lengths a data file's own lengths (`found`, possibly none: one sequence) and a lengths file give.
std::vector<Eigen::Index> resolve_lengths(std::vector<Eigen::Index> found, const std::optional<std::filesystem::path>& lengths, Eigen::Index rows) {
  if (lengths) found = read_lengths(*lengths);
  if (found.empty()) found.push_back(rows);
  return found;
}

hmm::SequenceSet read_whole(const std::filesystem::path& data, const std::optional<std::filesystem::path>& lengths) {
  const std::string name = data.string();
  RowMatrix frames;
  std::vector<Eigen::Index> found;
  const auto extension = data.extension();
  if (extension == ".npz") {
    const auto arrays = read_npz(data);
    const auto x = arrays.find("X");
    if (x == arrays.end()) fail("{}: no member 'X' (frames)", name);
    frames = frames_from_npy(x->second, name + " [X]");
    if (const auto l = arrays.find("lengths"); l != arrays.end())
      for (auto v : l->second.to_int64(name + " [lengths]")) found.push_back(checked_length(v, name + " [lengths]"));
  } else if (extension == ".npy") {
    frames = frames_from_npy(read_npy(data), name);
  } else {
    Text text = read_text(data);
    frames = std::move(text.frames);
    found = std::move(text.blocks);
  }
  found = resolve_lengths(std::move(found), lengths, frames.rows());
  return hmm::SequenceSet(std::move(frames), std::move(found), name);
}

}  // namespace

hmm::SequenceSet load_sequences(const std::filesystem::path& data, const std::optional<std::filesystem::path>& lengths) {
  const SequencesFile file(data, lengths);
  return file.read(0, file.size());
}

SequencesFile::SequencesFile(const std::filesystem::path& data, const std::optional<std::filesystem::path>& lengths) : name_(data.string()) {
  require_regular_file(data);
  const auto extension = data.extension();
  std::optional<NpyRows> rows;
  std::vector<Eigen::Index> found;
  if (extension == ".npy") {
    rows = NpyRows::open(data);
  } else if (extension == ".npz") {
    rows = NpyRows::open(data, "X");
    if (rows) {
      // The lengths member alone (read_npz would read X too).
      const std::string where = name_ + " [lengths]";
      if (const std::optional<NpyArray> l = read_npz_member(data, "lengths"))
        for (auto v : l->to_int64(where)) found.push_back(checked_length(v, where));
    }
  }
  if (!rows) {
    whole_ = read_whole(data, lengths);
    lengths_ = whole_.lengths();
    dim_ = whole_.dim();
    frames_ = whole_.total_frames();
  } else {
    if (rows->rows() == 0 || rows->cols() == 0) fail("{}: the array is empty", name_ + (extension == ".npz" ? " [X]" : ""));
    lengths_ = resolve_lengths(std::move(found), lengths, rows->rows());
    dim_ = rows->cols();
    frames_ = rows->rows();
    rows_ = std::make_unique<NpyRows>(std::move(*rows));
  }
  offsets_ = hmm::sequence_offsets(lengths_, frames_, name_);
}

SequencesFile::SequencesFile(SequencesFile&&) noexcept = default;
SequencesFile::~SequencesFile() = default;

hmm::SequenceSet SequencesFile::read(Eigen::Index first, Eigen::Index last) const {
  if (first < 0 || last > size() || first >= last) fail("{}: sequences [{}, {}) of {}", name_, first, last, size());
  if (!rows_) return first == 0 && last == size() ? whole_ : whole_.slice(first, last);
  const Eigen::Index begin = offsets_[std::size_t(first)], end = offsets_[std::size_t(last)];
  RowMatrix frames(end - begin, dim_);
  rows_->read_rows(begin, end, frames.data());
  return hmm::SequenceSet(std::move(frames), std::vector<Eigen::Index>(lengths_.begin() + first, lengths_.begin() + last), name_);
}

hmm::SequenceShard SequencesFile::shard(Eigen::Index first, Eigen::Index last) const {
  if (first == last) return {hmm::SequenceSet(), lengths_, first};
  return {read(first, last), lengths_, first};
}

void save_sequences(const std::filesystem::path& path, const hmm::SequenceSet& data) {
  std::vector<std::int64_t> lengths(data.lengths().begin(), data.lengths().end());
  write_npz(path, {{"X", format_npy(data.frames().data(), {data.total_frames(), data.dim()})},
                   {"lengths", format_npy(lengths.data(), {std::int64_t(lengths.size())})}});
}

}  // namespace avmap::io
