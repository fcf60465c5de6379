// How the avmap commands report: progress lines and results on standard
// output (JSON lines with --json, nothing but results with -q), warnings and
// errors on standard error.
#pragma once

#include "commands.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"

#include <cerrno>
#include <chrono>
#include <cstring>
#include <cstdio>
#include <string>
#include <string_view>

namespace avmap::apps {

// Bytes on standard output, flushed; a failed write (a full disk, a closed
// pipe) throws avmap::Error instead of passing unnoticed.
inline void write_stdout(std::string_view text) {
  errno = 0;
  if (std::fwrite(text.data(), 1, text.size(), stdout) != text.size() || std::fflush(stdout) != 0)
    fail("cannot write standard output: {}", std::strerror(errno ? errno : EIO));
}

inline void print_line(const std::string& line) { write_stdout(line + "\n"); }
inline void print_json(const nlohmann::json& j) { print_line(j.dump()); }

// "1 utterance", "3 utterances" (plural: singular + "s" unless given).
inline std::string count_of(std::size_t n, std::string_view singular, std::string_view plural = {}) {
  return fmt::format("{} {}", n, n == 1 ? std::string(singular) : plural.empty() ? std::string(singular) + "s" : std::string(plural));
}

// ", 13 log-likelihood decreases" for a training summary ("" for none): with
// --cov-reg shrink they are expected, and the note says why (README,
// "Covariance regularisation").
inline std::string decreases_note(int decreases, const kernels::CovarianceRegularization& regularization) {
  if (decreases == 0) return {};
  std::string note = fmt::format(", {}", count_of(std::size_t(decreases), "log-likelihood decrease"));
  if (regularization.method == kernels::RegularizationMethod::shrink)
    note += " (expected with --cov-reg shrink: its M-step pulls each covariance toward its own diagonal, which is not the "
            "likelihood's maximum, so EM's monotonicity does not hold)";
  return note;
}

// "; on 3 ranks" under mpirun, "" alone.
inline std::string ranks_note(const pipeline::Processes& processes) {
  return processes.distributed() ? fmt::format("; on {} ranks", processes.size()) : std::string();
}

// An iteration's relative log-likelihood change as both training commands
// print it: "-" (JSON null) on the first, which has nothing to compare with.
inline std::string change_text(int iteration, double relative_change) {
  return iteration == 1 ? fmt::format("{:>10}", "-") : fmt::format("{:10.3e}", relative_change);
}
inline nlohmann::json change_json(int iteration, double relative_change) {
  return iteration == 1 ? nlohmann::json(nullptr) : nlohmann::json(relative_change);
}

// Whether warnings are printed (under mpirun, rank 0's only).
inline bool& warnings_printed() {
  static bool printed = true;
  return printed;
}

// One warning line on standard error.
inline void warn(std::string_view who, std::string_view what) {
  if (!warnings_printed()) return;
  std::fprintf(stderr, "avmap: warning: %.*s: %.*s\n", int(who.size()), who.data(), int(what.size()), what.data());
  std::fflush(stderr);
}

// Throttled progress of a long step (at most one line every two seconds, and
// the last one): "features: 40/111 utterances (12 from the cache)".
class ProgressLine {
 public:
  ProgressLine(const Output& output, std::string what) : output_(output), what_(std::move(what)) {}
  void update(std::size_t done, std::size_t total, std::size_t cached) {
    if (output_.quiet) return;
    const auto now = std::chrono::steady_clock::now();
    if (done != total && now - last_ < std::chrono::seconds(2)) return;
    last_ = now;
    if (output_.json)
      print_json({{"progress", what_}, {"done", done}, {"total", total}, {"cached", cached}});
    else
      print_line(fmt::format("{}: {}/{} ({} from the cache)", what_, done, count_of(total, "utterance"), cached));
  }

 private:
  const Output& output_;
  std::string what_;
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace avmap::apps
