// avmap::Error, the one exception type of the library, and debug-only checks.
#pragma once

#include <fmt/format.h>

#include <stdexcept>
#include <string>

namespace avmap {

// Thrown by every public entry point on bad input. The message names the
// function, the input and what is wrong, e.g.
//   "fit: sequence 12: frame 40, dimension 3 is NaN".
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// Throws avmap::Error with a fmt-formatted message.
template <typename... Args>
[[noreturn]] void fail(fmt::format_string<Args...> format, Args&&... args) {
  throw Error(fmt::format(format, std::forward<Args>(args)...));
}

}  // namespace avmap

// Checks inside kernels: active in debug builds only.
#ifndef NDEBUG
#include <cstdio>
#include <cstdlib>
#define AVMAP_DCHECK(condition)                                                        \
  do {                                                                                 \
    if (!(condition)) {                                                                \
      std::fprintf(stderr, "%s:%d: AVMAP_DCHECK(%s) failed\n", __FILE__, __LINE__, #condition); \
      std::abort();                                                                    \
    }                                                                                  \
  } while (0)
#else
#define AVMAP_DCHECK(condition) \
  do {                          \
  } while (0)
#endif
