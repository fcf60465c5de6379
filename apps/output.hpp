// How the avmap commands report: progress lines and results on standard
// output (JSON lines with --json, nothing but results with -q), warnings and
// errors on standard error.
#pragma once

#include "commands.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <string>
#include <string_view>

namespace avmap::apps {

inline void print_line(const std::string& line) {
  std::fwrite(line.data(), 1, line.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}
inline void print_json(const nlohmann::json& j) { print_line(j.dump()); }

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
      print_line(fmt::format("{}: {}/{} utterances ({} from the cache)", what_, done, total, cached));
  }

 private:
  const Output& output_;
  std::string what_;
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace avmap::apps
