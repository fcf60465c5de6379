#include "avmap/hmm/threads.hpp"

#include "avmap/kernels/error.hpp"

#include <tbb/info.h>

#include <algorithm>

namespace avmap::hmm {

int max_worker_threads() noexcept { return std::max(64, kMaxThreadsPerCore * tbb::info::default_concurrency()); }

int worker_threads(int requested, std::string_view who) {
  if (requested < 0) fail("{}: the thread count must be 0 (all cores) or positive, got {}", who, requested);
  if (requested > max_worker_threads())
    fail("{}: {} threads is more than {} ({} per hardware thread of this machine's {}); 0 uses all cores", who, requested,
         max_worker_threads(), kMaxThreadsPerCore, tbb::info::default_concurrency());
  return requested > 0 ? requested : tbb::info::default_concurrency();
}

}  // namespace avmap::hmm
