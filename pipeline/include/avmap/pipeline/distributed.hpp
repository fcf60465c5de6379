// The processes of an MPI job (OpenMPI, Debian's libopenmpi-dev): every rank
// runs the same avmap command on the same files; Baum-Welch shards its
// statistics blocks over the ranks (hmm::BlockExchange), feature extraction
// shards the utterances, a sweep hands configurations out; rank 0 alone
// prints and writes. Without mpirun (or in a build without MPI,
// AVMAP_MPI=OFF) there is one process and nothing here communicates.
#pragma once

#include "avmap/hmm/baum_welch.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::pipeline {

inline constexpr int kAnyTag = -1;

class Processes {
 public:
  // Starts MPI when this process was launched by mpirun or srun (the
  // launcher's environment says so). Throws avmap::Error when it was
  // launched as one of several processes but avmap was built without MPI.
  static void start(int& argc, char**& argv);
  // MPI_Finalize, after a normal end.
  static void stop();
  static Processes& world();
  // Built with MPI.
  static bool available() noexcept;

  int rank() const noexcept { return rank_; }
  int size() const noexcept { return size_; }
  bool root() const noexcept { return rank_ == 0; }
  bool distributed() const noexcept { return size_ > 1; }

  // The Baum-Welch block exchange over all ranks (null alone).
  hmm::BlockExchange* exchange() noexcept { return distributed() ? exchange_.get() : nullptr; }

  // Ends every rank (MPI_Abort) with `status`; alone, std::exit.
  [[noreturn]] void abort(int status);

  // Collectives (every rank must call them, in the same order).
  std::vector<std::string> allgather(const std::string& mine);  // every rank's bytes, in rank order
  void barrier();
  // Every rank passes its `digest` of `what` (the command line, the data) and
  // a short description of it; when they are not all equal, every rank throws
  // avmap::Error naming the ranks that differ from rank 0 and their
  // descriptions, so that a job whose ranks would do different work (another
  // command, other files) fails at once instead of deadlocking or mixing.
  void agree(std::string_view what, std::uint64_t digest, std::string_view description);

  // Point to point, for the sweep's dynamic schedule: send bytes with a tag;
  // receive the next message with `tag` (kAnyTag: any) from any rank
  // (nothing within `wait_ms` milliseconds: nullopt).
  void send(int to, int tag, const std::string& bytes);
  struct Message {
    int from = 0, tag = 0;
    std::string bytes;
  };
  std::optional<Message> receive(int tag, int wait_ms);
  // Blocking receive from one rank.
  std::string receive_from(int from, int tag);

 private:
  Processes();
  int rank_ = 0, size_ = 1;
  std::unique_ptr<hmm::BlockExchange> exchange_;
};

// Contiguous runs of items [0, weights.size()) for `ranks` processes, balanced by the items' weights:
// rank r gets [bounds[r], bounds[r + 1]).
std::vector<std::size_t> balanced_shares(const std::vector<double>& weights, int ranks);

// Items [0, weights.size()) computed once over the ranks and known to every rank: each rank computes its
// balanced run (`compute(first, last)`), packs it (`pack(first, last)`, bytes), and unpacks every other
// rank's (`unpack(first, last, bytes)`). Without `processes` (or alone) compute(0, n) and nothing else.
// Every rank calls it with the same weights.
void share_items(Processes* processes, const std::vector<double>& weights, const std::function<void(std::size_t, std::size_t)>& compute,
                 const std::function<std::string(std::size_t, std::size_t)>& pack,
                 const std::function<void(std::size_t, std::size_t, const std::string&)>& unpack);

// A work queue over the ranks (the sweep's dynamic schedule): items [0, count) handed out in order by
// rank 0 as ranks ask for them. `compute(i)` runs item i on the rank that took it and returns its outcome
// as bytes; `report(bytes)` is called on rank 0 alone, serialised, for every item, as they finish. Rank 0
// works through the queue too, on a thread of its own (only its main thread calls MPI). Every rank calls
// it, with the same count; it returns on each when the queue is done (on rank 0, after every report).
void run_work_queue(Processes& processes, std::size_t count, const std::function<std::string(std::size_t)>& compute,
                    const std::function<void(const std::string&)>& report);

}  // namespace avmap::pipeline
