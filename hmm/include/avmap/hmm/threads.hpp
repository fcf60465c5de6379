// How many worker threads a TBB arena gets for a requested count.
#pragma once

#include <string_view>

namespace avmap::hmm {

// A request beyond this many threads per hardware thread is refused: it buys
// nothing and, past a few tens of thousands, TBB's allocator fails.
inline constexpr int kMaxThreadsPerCore = 8;

// The most threads a request may name on this machine (kMaxThreadsPerCore ×
// the hardware threads TBB sees, at least 64).
int max_worker_threads() noexcept;

// `requested` worker threads, 0 meaning all cores (TBB's default
// concurrency); throws avmap::Error naming `who` when it is negative or above
// max_worker_threads().
int worker_threads(int requested, std::string_view who = "threads");

}  // namespace avmap::hmm
