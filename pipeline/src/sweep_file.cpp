// A sweep file's rows (sweep_file.hpp).
#include "avmap/pipeline/sweep_file.hpp"

#include "avmap/io/csv.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <iterator>
#include <cstdlib>
#include <sstream>
#include <type_traits>
#include <variant>

namespace avmap::pipeline {
namespace {

// The versions of the file format, by what each added: the first files; the event columns
// (decreases, hmmi_cap_hits, hmmi_decreases); the error column (the current files).
constexpr int kFirstFiles = 0, kEventColumns = 1, kErrorColumn = 2, kCurrent = kErrorColumn;

// The result columns after the configuration's, in file order: name, the version that added it, the
// member it holds and, for a real number, how it is written.
struct ResultColumn {
  std::string_view name;
  int since;
  std::variant<int SweepRow::*, bool SweepRow::*, double SweepRow::*> member;
  std::string_view format = "";
};
const ResultColumn kResultColumns[] = {
    {"iterations", kFirstFiles, &SweepRow::iterations},
    {"converged", kFirstFiles, &SweepRow::converged},
    {"log_likelihood", kFirstFiles, &SweepRow::log_likelihood, "{:.10g}"},
    {"train_seconds", kFirstFiles, &SweepRow::train_seconds, "{:.4f}"},
    {"synth_seconds", kFirstFiles, &SweepRow::synth_seconds, "{:.4f}"},
    {"hmmi_iterations", kFirstFiles, &SweepRow::hmmi_iterations, "{:.3f}"},
    {"decreases", kEventColumns, &SweepRow::decreases},
    {"hmmi_cap_hits", kEventColumns, &SweepRow::hmmi_cap_hits},
    {"hmmi_decreases", kEventColumns, &SweepRow::hmmi_decreases},
};
// Per evaluation split: cc_mean_SPLIT, then per articulator these three, as NAME_ARTICULATOR_SPLIT.
struct ScoreColumn {
  std::string_view name;
  std::vector<double> SweepRow::Scores::*values;
};
const ScoreColumn kScoreColumns[] = {{"cc", &SweepRow::Scores::cc}, {"nmse", &SweepRow::Scores::nmse}, {"cc_sentence", &SweepRow::Scores::cc_sentence}};
constexpr std::string_view kScoreFormat = "{:.6f}";
constexpr int kConfigColumns = 8;

std::vector<std::string> split_names(const std::string& header) {
  std::vector<std::string> names;
  std::istringstream in(header);
  for (std::string name; std::getline(in, name, ',');) names.push_back(name);
  return names;
}

// The columns a file of `version` had, of the current header's.
std::vector<std::string> columns_of_version(const std::vector<std::string>& current, int version) {
  std::vector<std::string> out;
  for (const auto& name : current) {
    const auto result = std::find_if(std::begin(kResultColumns), std::end(kResultColumns), [&](const auto& c) { return c.name == name; });
    if (result != std::end(kResultColumns) && result->since > version) continue;
    if (name == "error" && version < kErrorColumn) continue;
    out.push_back(name);
  }
  return out;
}

std::string join(const std::vector<std::string>& fields) {
  std::string out;
  for (std::size_t i = 0; i < fields.size(); ++i) out += (i ? "," : "") + fields[i];
  return out;
}

double parse_real(const std::string& text, std::string_view where, std::string_view column) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);  // "nan" and "inf" as fmt writes them
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE) fail("{}: {} '{}' is not a number", where, column, text);
  return v;
}

int parse_int(const std::string& text, std::string_view where, std::string_view column) {
  int v = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (error != std::errc() || end != text.data() + text.size()) fail("{}: {} '{}' is not a whole number", where, column, text);
  return v;
}

}  // namespace

double SweepRow::Scores::mean_cc() const {
  double sum = 0.0;
  for (double c : cc) sum += c;
  return cc.empty() ? 0.0 : sum / double(cc.size());
}

std::string sweep_header(const std::vector<std::string>& eval_splits, const std::vector<std::string>& articulators) {
  std::string h(kSweepConfigColumns);
  for (const auto& c : kResultColumns) h += fmt::format(",{}", c.name);
  for (const auto& s : eval_splits) {
    h += fmt::format(",cc_mean_{}", s);
    for (const auto& a : articulators)
      for (const auto& c : kScoreColumns) h += fmt::format(",{}_{}_{}", c.name, a, s);
  }
  return h + ",error";
}

std::string format_sweep_row(const SweepRow& r, bool exact) {
  std::string line = r.config.key();
  const auto real = [&](double v, std::string_view format) {
    line += ',';
    fmt::format_to(std::back_inserter(line), fmt::runtime(exact ? std::string_view("{}") : format), v);
  };
  for (const auto& c : kResultColumns)
    std::visit(
        [&](auto member) {
          using T = std::remove_cvref_t<decltype(r.*member)>;
          if constexpr (std::is_same_v<T, double>) real(r.*member, c.format);
          else fmt::format_to(std::back_inserter(line), ",{}", int(r.*member));
        },
        c.member);
  for (const auto& s : r.splits) {
    const auto score = [&](double v) { real(v, kScoreFormat); };
    score(s.mean_cc());
    for (std::size_t a = 0; a < s.cc.size(); ++a)
      for (const auto& c : kScoreColumns) score((s.*c.values)[a]);
  }
  return line + ",";  // no error
}

SweepRow parse_sweep_row(const std::string& line, const std::string& header, std::string_view where) {
  const std::vector<std::string> names = split_names(header), fields = io::split_csv_line(line, where);
  if (fields.size() != names.size()) fail("{}: row has {} columns, the header {}", where, fields.size(), names.size());
  if (!fields.back().empty()) fail("{}: the row of a configuration that failed ({})", where, fields.back());
  SweepRow r;
  r.config = SweepConfig::parse({fields.begin(), fields.begin() + kConfigColumns}, where);
  std::size_t at = kConfigColumns;
  for (const auto& c : kResultColumns) {
    const std::string& text = fields[at++];
    std::visit(
        [&](auto member) {
          using T = std::remove_cvref_t<decltype(r.*member)>;
          if constexpr (std::is_same_v<T, double>) r.*member = parse_real(text, where, c.name);
          else if constexpr (std::is_same_v<T, bool>) r.*member = parse_int(text, where, c.name) != 0;
          else r.*member = parse_int(text, where, c.name);
        },
        c.member);
  }
  // The score columns: per split its mean, then 3 per articulator.
  const std::size_t score_columns = names.size() - 1 - at;
  const auto splits = std::size_t(std::count_if(names.begin(), names.end(), [](const auto& n) { return n.rfind("cc_mean_", 0) == 0; }));
  if (splits == 0 || score_columns % splits != 0 || (score_columns / splits - 1) % std::size(kScoreColumns) != 0)
    fail("{}: the header's score columns are not whole splits", where);
  const std::size_t articulators = (score_columns / splits - 1) / std::size(kScoreColumns);
  for (std::size_t s = 0; s < splits; ++s) {
    SweepRow::Scores scores;
    ++at;  // the mean, which the articulators' give
    for (std::size_t a = 0; a < articulators; ++a)
      for (const auto& c : kScoreColumns) (scores.*c.values).push_back(parse_real(fields[at], where, names[at])), ++at;
    r.splits.push_back(std::move(scores));
  }
  return r;
}

std::string format_failed_sweep_row(const SweepConfig& config, const std::string& error, const std::string& header) {
  // The configuration, empty results, the message on one line (a CSV text field, quoted where it must be).
  std::string message = error.empty() ? "failed without a message" : error;
  for (char& c : message)
    if (c == '\n' || c == '\r') c = ' ';
  const auto columns = std::count(header.begin(), header.end(), ',') + 1;
  return config.key() + std::string(std::size_t(columns - kConfigColumns - 1), ',') + "," + io::csv_field(message);
}

bool sweep_row_failed(const std::string& line) { return !line.empty() && line.back() != ','; }

std::map<std::string, std::string> read_sweep_file(const std::filesystem::path& path, const std::string& header, bool* upgraded) {
  std::map<std::string, std::string> rows;
  if (upgraded) *upgraded = false;
  if (!std::filesystem::exists(path)) return rows;
  std::istringstream in(io::read_file(path));
  std::string line;
  if (!std::getline(in, line)) return rows;
  // Which version wrote the file: its header is the current one without the columns added since.
  const std::vector<std::string> current = split_names(header);
  int version = kCurrent;
  while (version >= 0 && join(columns_of_version(current, version)) != line) --version;
  if (version < 0) {
    const auto have = split_names(line);
    std::size_t i = 0;
    while (i < have.size() && i < current.size() && have[i] == current[i]) ++i;
    fail("{}: this sweep file has other columns (column {}: '{}', this sweep's: '{}'); give a new --output", path.string(), i + 1,
         i < have.size() ? have[i] : "", i < current.size() ? current[i] : "");
  }
  if (upgraded) *upgraded = version < kCurrent;
  const std::vector<std::string> columns = columns_of_version(current, version);
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    const std::string where = fmt::format("{}:{}", path.string(), number);
    std::vector<std::string> fields = io::split_csv_line(line, where);
    if (fields.size() != columns.size()) fail("{}: row has {} columns, the header {}", where, fields.size(), columns.size());
    if (version < kCurrent) {  // the columns added since, empty (not recorded then; an older row is one that worked)
      std::vector<std::string> now;
      for (const auto& name : current) {
        const auto old = std::find(columns.begin(), columns.end(), name);
        now.push_back(old == columns.end() ? std::string() : fields[std::size_t(old - columns.begin())]);
      }
      fields = std::move(now);
      line = join(fields);
    }
    rows[join({fields.begin(), fields.begin() + kConfigColumns})] = line;
  }
  return rows;
}

}  // namespace avmap::pipeline
