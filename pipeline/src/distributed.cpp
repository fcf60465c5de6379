#include "avmap/pipeline/distributed.hpp"

#include "avmap/kernels/error.hpp"

#include <atomic>
#include <cmath>
#include <chrono>
#include <deque>
#include <exception>
#include <mutex>
#include <cstdlib>
#include <thread>

#ifdef AVMAP_HAVE_MPI
#include <mpi.h>
#endif

namespace avmap::pipeline {
namespace {

// How many processes the launcher started, from its environment (OpenMPI,
// PMIx, Slurm's PMI); 1 when this process was started on its own.
int launched_size() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE"})
    if (const char* v = std::getenv(name)) {
      const int n = std::atoi(v);
      if (n >= 1) return n;
    }
  return 1;
}

bool started = false;

#ifdef AVMAP_HAVE_MPI
void check(int status, const char* what) {
  if (status != MPI_SUCCESS) {
    char text[MPI_MAX_ERROR_STRING];
    int length = 0;
    MPI_Error_string(status, text, &length);
    fail("MPI {}: {}", what, std::string(text, std::size_t(length)));
  }
}

// Every rank's block statistics, in block order: the ranks own contiguous
// block ranges in rank order, so rank order is block order.
class MpiExchange final : public hmm::BlockExchange {
 public:
  MpiExchange(int rank, int size) : rank_(rank), size_(size) {
    // A test hook: AVMAP_FAIL_RANK=r makes rank r fail at its second exchange,
    // in the middle of training, as a real failure there would.
    if (const char* v = std::getenv("AVMAP_FAIL_RANK")) fail_ = std::atoi(v) == rank;
  }
  int rank() const override { return rank_; }
  int ranks() const override { return size_; }
  std::vector<double> allgather(std::span<const double> mine, const std::vector<std::size_t>& owned) override {
    if (fail_ && ++calls_ == 2) fail("injected failure at the block exchange (AVMAP_FAIL_RANK={}, a test hook)", rank_);
    if (owned.size() != std::size_t(size_) || owned[std::size_t(rank_)] != mine.size())
      fail("block exchange: rank {} holds {} doubles, its share says {}", rank_, mine.size(), owned[std::size_t(rank_)]);
    const auto ranks = static_cast<std::size_t>(size_);
    std::vector<std::size_t> displacements(ranks, 0);
    std::size_t total = 0;
    for (std::size_t r = 0; r < ranks; ++r) displacements[r] = total, total += owned[r];
    std::vector<double> all(total);
    if (total < (std::size_t(1) << 31)) {
      std::vector<int> counts(ranks), starts(ranks);
      for (std::size_t r = 0; r < ranks; ++r) counts[r] = int(owned[r]), starts[r] = int(displacements[r]);
      check(MPI_Allgatherv(mine.data(), int(mine.size()), MPI_DOUBLE, all.data(), counts.data(), starts.data(), MPI_DOUBLE,
                           MPI_COMM_WORLD),
            "allgather of block statistics");
    } else {
      // Beyond int counts: each rank's part broadcast in rounds of 2^30 doubles.
      for (std::size_t root = 0; root < ranks; ++root) {
        double* at = all.data() + displacements[root];
        if (int(root) == rank_) std::copy(mine.begin(), mine.end(), at);
        for (std::size_t done = 0; done < owned[root];) {
          const int n = int(std::min<std::size_t>(owned[root] - done, std::size_t(1) << 30));
          check(MPI_Bcast(at + done, n, MPI_DOUBLE, int(root), MPI_COMM_WORLD), "broadcast of block statistics");
          done += std::size_t(n);
        }
      }
    }
    return all;
  }
  // In rounds of kChunk doubles (MPI counts are int); an empty span is one empty message.
  void send(int to, std::span<const double> values) override {
    std::size_t done = 0;
    do {
      const int n = int(std::min(values.size() - done, kChunk));
      check(MPI_Send(values.data() + done, n, MPI_DOUBLE, to, kStatisticsTag, MPI_COMM_WORLD), "send of block statistics");
      done += std::size_t(n);
    } while (done < values.size());
  }
  void receive(int from, std::span<double> into) override {
    std::size_t done = 0;
    do {
      const int n = int(std::min(into.size() - done, kChunk));
      check(MPI_Recv(into.data() + done, n, MPI_DOUBLE, from, kStatisticsTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
            "receive of block statistics");
      done += std::size_t(n);
    } while (done < into.size());
  }
  void broadcast(std::span<double> values, int root) override {
    for (std::size_t done = 0; done < values.size();) {
      const int n = int(std::min<std::size_t>(values.size() - done, kChunk));
      check(MPI_Bcast(values.data() + done, n, MPI_DOUBLE, root, MPI_COMM_WORLD), "broadcast of block statistics");
      done += std::size_t(n);
    }
  }

 private:
  static constexpr std::size_t kChunk = std::size_t(1) << 30;  // doubles per MPI call (int counts)
  static constexpr int kStatisticsTag = 0x5742;                 // distinct from the sweep's tags
  int rank_, size_;
  bool fail_ = false;
  int calls_ = 0;
};
#endif

}  // namespace

bool Processes::available() noexcept {
#ifdef AVMAP_HAVE_MPI
  return true;
#else
  return false;
#endif
}

Processes::Processes() = default;

Processes& Processes::world() {
  static Processes p;
  return p;
}

void Processes::start(int& argc, char**& argv) {
  [[maybe_unused]] Processes& p = world();
  const int launched = launched_size();
#ifdef AVMAP_HAVE_MPI
  if (launched > 1 || std::getenv("OMPI_COMM_WORLD_RANK") || std::getenv("PMIX_RANK")) {
    int provided = 0;
    check(MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided), "init");
    started = true;
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
    MPI_Comm_rank(MPI_COMM_WORLD, &p.rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &p.size_);
    p.exchange_ = std::make_unique<MpiExchange>(p.rank_, p.size_);
  }
#else
  (void)argc, (void)argv;
  if (launched > 1)
    fail("launched as one of {} processes (mpirun or srun), but this avmap was built without MPI: each would run the whole "
         "job; build with -DAVMAP_MPI=ON (libopenmpi-dev), or run one process",
         launched);
#endif
}

void Processes::stop() {
#ifdef AVMAP_HAVE_MPI
  if (started) MPI_Finalize();
  started = false;
#endif
}

void Processes::abort(int status) {
#ifdef AVMAP_HAVE_MPI
  if (started && size_ > 1) MPI_Abort(MPI_COMM_WORLD, status);
#endif
  std::exit(status);
}

std::vector<std::string> Processes::allgather(const std::string& mine) {
  if (!distributed()) return {mine};
#ifdef AVMAP_HAVE_MPI
  const long long length = (long long)mine.size();
  std::vector<long long> lengths(static_cast<std::size_t>(size_));
  check(MPI_Allgather(&length, 1, MPI_LONG_LONG, lengths.data(), 1, MPI_LONG_LONG, MPI_COMM_WORLD), "allgather of lengths");
  std::vector<int> counts(static_cast<std::size_t>(size_)), displacements(static_cast<std::size_t>(size_));
  long long total = 0;
  for (int r = 0; r < size_; ++r) {
    if (total + lengths[std::size_t(r)] >= (1ll << 31)) fail("allgather: more than 2 GiB in all");
    counts[std::size_t(r)] = int(lengths[std::size_t(r)]);
    displacements[std::size_t(r)] = int(total);
    total += lengths[std::size_t(r)];
  }
  std::string all(std::size_t(total), '\0');
  check(MPI_Allgatherv(mine.data(), int(mine.size()), MPI_CHAR, all.data(), counts.data(), displacements.data(), MPI_CHAR,
                       MPI_COMM_WORLD),
        "allgather");
  std::vector<std::string> out;
  for (int r = 0; r < size_; ++r) out.push_back(all.substr(std::size_t(displacements[std::size_t(r)]), std::size_t(counts[std::size_t(r)])));
  return out;
#else
  return {mine};
#endif
}

void Processes::agree(std::string_view what, std::uint64_t digest, std::string_view description) {
  if (!distributed()) return;
  const std::string mine = fmt::format("{:016x}{}", digest, description.substr(0, 300));
  const std::vector<std::string> all = allgather(mine);
  std::string differ;
  for (std::size_t r = 1; r < all.size(); ++r)
    if (all[r].substr(0, 16) != all[0].substr(0, 16))
      differ += fmt::format("; rank {}: {}", r, all[r].substr(16));
  if (!differ.empty())
    fail("the ranks disagree on {} (every rank must run the same command on the same data): rank 0: {}{}", what, all[0].substr(16),
         differ);
}

void Processes::barrier() {
#ifdef AVMAP_HAVE_MPI
  if (distributed()) check(MPI_Barrier(MPI_COMM_WORLD), "barrier");
#endif
}

void Processes::send(int to, int tag, const std::string& bytes) {
#ifdef AVMAP_HAVE_MPI
  if (bytes.size() >= (std::size_t(1) << 31)) fail("send: message of {} bytes", bytes.size());
  check(MPI_Send(bytes.data(), int(bytes.size()), MPI_CHAR, to, tag, MPI_COMM_WORLD), "send");
#else
  (void)to, (void)tag, (void)bytes;
  fail("send: avmap was built without MPI");
#endif
}

std::optional<Processes::Message> Processes::receive(int tag, int wait_ms) {
#ifdef AVMAP_HAVE_MPI
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(wait_ms);
  for (;;) {
    int flag = 0;
    MPI_Status status;
    check(MPI_Iprobe(MPI_ANY_SOURCE, tag == kAnyTag ? MPI_ANY_TAG : tag, MPI_COMM_WORLD, &flag, &status), "probe");
    if (flag) {
      int count = 0;
      MPI_Get_count(&status, MPI_CHAR, &count);
      Message m;
      m.from = status.MPI_SOURCE;
      m.tag = status.MPI_TAG;
      m.bytes.resize(std::size_t(count));
      check(MPI_Recv(m.bytes.data(), count, MPI_CHAR, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "receive");
      return m;
    }
    if (std::chrono::steady_clock::now() >= until) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
#else
  (void)tag, (void)wait_ms;
  return std::nullopt;
#endif
}

std::string Processes::receive_from(int from, int tag) {
#ifdef AVMAP_HAVE_MPI
  MPI_Status status;
  check(MPI_Probe(from, tag, MPI_COMM_WORLD, &status), "probe");
  int count = 0;
  MPI_Get_count(&status, MPI_CHAR, &count);
  std::string bytes(std::size_t(count), '\0');
  check(MPI_Recv(bytes.data(), count, MPI_CHAR, from, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "receive");
  return bytes;
#else
  (void)from, (void)tag;
  fail("receive: avmap was built without MPI");
#endif
}

void run_work_queue(Processes& processes, std::size_t count, const std::function<std::string(std::size_t)>& compute,
                    const std::function<void(const std::string&)>& report) {
  constexpr int kRequest = 101, kAssign = 102, kResult = 103;
  if (!processes.root()) {
    for (;;) {
      processes.send(0, kRequest, "");
      const long i = std::stol(processes.receive_from(0, kAssign));
      if (i < 0) return;
      processes.send(0, kResult, compute(std::size_t(i)));
    }
  }
  std::mutex queue;
  std::size_t next = 0;
  auto take = [&]() -> long {
    std::lock_guard lock(queue);
    return next < count ? long(next++) : -1;
  };
  // Rank 0's own share, computed on a worker thread and reported from this one.
  std::deque<std::string> local;
  std::mutex local_lock;
  std::atomic<bool> local_done{false};
  std::exception_ptr local_error;
  std::thread worker([&] {
    try {
      for (long i; (i = take()) >= 0;) {
        std::string out = compute(std::size_t(i));
        std::lock_guard lock(local_lock);
        local.push_back(std::move(out));
      }
    } catch (...) {
      local_error = std::current_exception();
    }
    local_done = true;
  });
  auto drain = [&] {
    for (;;) {
      std::unique_lock lock(local_lock);
      if (local.empty()) return;
      std::string out = std::move(local.front());
      local.pop_front();
      lock.unlock();
      report(out);
    }
  };
  int active = processes.size() - 1;
  try {
    while (active > 0 || !local_done) {
      drain();
      if (auto m = processes.receive(kAnyTag, 20)) {
        if (m->tag == kRequest) {
          const long i = take();
          processes.send(m->from, kAssign, std::to_string(i));
          if (i < 0) --active;
        } else if (m->tag == kResult) {
          report(m->bytes);
        }
      }
    }
  } catch (...) {
    {
      std::lock_guard lock(queue);
      next = count;  // the worker stops after its item
    }
    worker.join();
    throw;
  }
  worker.join();
  if (local_error) std::rethrow_exception(local_error);
  drain();
}

std::vector<std::size_t> balanced_shares(const std::vector<double>& weights, int ranks) {
  if (ranks < 1) fail("balanced_shares: {} ranks", ranks);
  std::vector<double> before(weights.size() + 1, 0.0);  // weight of items [0, i)
  for (std::size_t i = 0; i < weights.size(); ++i) before[i + 1] = before[i] + weights[i];
  std::vector<std::size_t> share = {0};
  for (int r = 1; r < ranks; ++r) {
    const double target = before.back() * double(r) / double(ranks);
    std::size_t best = share.back();
    for (std::size_t i = share.back(); i <= weights.size(); ++i)
      if (std::abs(before[i] - target) < std::abs(before[best] - target)) best = i;
    share.push_back(best);
  }
  share.push_back(weights.size());
  return share;
}

void share_items(Processes* processes, const std::vector<double>& weights, const std::function<void(std::size_t, std::size_t)>& compute,
                 const std::function<std::string(std::size_t, std::size_t)>& pack,
                 const std::function<void(std::size_t, std::size_t, const std::string&)>& unpack) {
  if (!processes || !processes->distributed()) {
    compute(0, weights.size());
    return;
  }
  const std::vector<std::size_t> share = balanced_shares(weights, processes->size());
  const auto r = std::size_t(processes->rank());
  compute(share[r], share[r + 1]);
  const std::vector<std::string> parts = processes->allgather(pack(share[r], share[r + 1]));
  for (std::size_t q = 0; q < parts.size(); ++q)
    if (q != r) unpack(share[q], share[q + 1], parts[q]);
}

}  // namespace avmap::pipeline
