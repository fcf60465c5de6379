#include "avmap/io/files.hpp"

#include "avmap/kernels/error.hpp"

#include <array>
#include <atomic>
#include <cerrno>
#include <climits>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

namespace avmap::io {

std::string not_a_regular_file(const std::filesystem::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    switch (errno) {
      case ENOENT: return "no such file";
      case ENOTDIR: return "no such file (a part of its path is not a folder)";
      case ELOOP: return "is a symbolic link loop";
      case EACCES: return "permission denied";
      case ENAMETOOLONG: return "the file name is too long";
      default: return std::strerror(errno);
    }
  }
  if (S_ISREG(st.st_mode)) return {};
  if (S_ISDIR(st.st_mode)) return "is a directory, not a file";
  if (S_ISFIFO(st.st_mode)) return "is a FIFO (a named pipe), not a regular file";
  if (S_ISCHR(st.st_mode)) return "is a character device, not a regular file";
  if (S_ISBLK(st.st_mode)) return "is a block device, not a regular file";
  if (S_ISSOCK(st.st_mode)) return "is a socket, not a regular file";
  return "is not a regular file";
}

void require_regular_file(const std::filesystem::path& path, std::string_view name) {
  if (const std::string what = not_a_regular_file(path); !what.empty())
    fail("{}: {}", name.empty() ? path.string() : std::string(name), what);
}

std::string read_file(const std::filesystem::path& path) {
  require_regular_file(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail("{}: cannot open: {}", path.string(), std::strerror(errno));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) fail("{}: read error", path.string());
  return std::move(buffer).str();
}

// ---- cleanup on signals ----

namespace {

// Fixed slots, so that the handler touches no allocator: 0 free, 1 being
// filled, 2 a path to remove, 3 a process to kill.
struct CleanupSlot {
  std::atomic<int> state{0};
  int pid = 0;
  char path[PATH_MAX] = {};
};
constexpr int kCleanupSlots = 64;
std::array<CleanupSlot, kCleanupSlots> cleanup_slots;
constexpr std::array<int, 4> kCleanupSignals = {SIGINT, SIGTERM, SIGHUP, SIGQUIT};

extern "C" void clean_up_and_reraise(int signal_number) {
  for (CleanupSlot& s : cleanup_slots) {
    const int state = s.state.load(std::memory_order_acquire);
    if (state == 2) ::unlink(s.path);
    if (state == 3 && s.pid > 0) ::kill(pid_t(s.pid), SIGKILL);
  }
  // End as the signal would have ended the program.
  struct sigaction plain {};
  plain.sa_handler = SIG_DFL;
  sigemptyset(&plain.sa_mask);
  ::sigaction(signal_number, &plain, nullptr);
  ::raise(signal_number);
}

// Only where the signal would end the program: a host that handles one
// itself (Python's SIGINT, say) keeps its handler.
void install_cleanup_handlers() {
  static const bool installed = [] {
    for (const int s : kCleanupSignals) {
      struct sigaction current {};
      if (::sigaction(s, nullptr, &current) != 0 || current.sa_handler != SIG_DFL || (current.sa_flags & SA_SIGINFO)) continue;
      struct sigaction handler {};
      handler.sa_handler = clean_up_and_reraise;
      sigemptyset(&handler.sa_mask);
      for (const int other : kCleanupSignals) sigaddset(&handler.sa_mask, other);
      ::sigaction(s, &handler, nullptr);
    }
    return true;
  }();
  (void)installed;
}

int claim_cleanup_slot() {
  install_cleanup_handlers();
  for (int i = 0; i < kCleanupSlots; ++i) {
    int expected = 0;
    if (cleanup_slots[std::size_t(i)].state.compare_exchange_strong(expected, 1, std::memory_order_acq_rel)) return i;
  }
  return -1;  // all in use: this one is not cleaned up on a signal
}

}  // namespace

CleanupOnSignal::CleanupOnSignal(const std::filesystem::path& path) {
  const std::string& p = path.native();
  if (p.size() >= PATH_MAX || (slot_ = claim_cleanup_slot()) < 0) return;
  CleanupSlot& s = cleanup_slots[std::size_t(slot_)];
  std::memcpy(s.path, p.c_str(), p.size() + 1);
  s.state.store(2, std::memory_order_release);
}

CleanupOnSignal::CleanupOnSignal(int child_pid) {
  if (child_pid <= 0 || (slot_ = claim_cleanup_slot()) < 0) return;
  CleanupSlot& s = cleanup_slots[std::size_t(slot_)];
  s.pid = child_pid;
  s.state.store(3, std::memory_order_release);
}

CleanupOnSignal::~CleanupOnSignal() {
  if (slot_ >= 0) cleanup_slots[std::size_t(slot_)].state.store(0, std::memory_order_release);
}

// ---- atomic writes ----

namespace {

// Temporary files of `path` left by writers that were killed mid-write
// (".<name>.tmp-<pid>-<random>" whose process no longer exists) are removed.
void remove_stale_temporaries(const std::filesystem::path& path) {
  const std::string prefix = fmt::format(".{}.tmp-", path.filename().string());
  const std::filesystem::path folder = path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path();
  std::error_code ec;
  for (auto it = std::filesystem::directory_iterator(folder, ec); !ec && it != std::filesystem::directory_iterator(); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    long pid = 0;
    const char* digits = name.c_str() + prefix.size();
    char* end = nullptr;
    pid = std::strtol(digits, &end, 10);
    if (end == digits || *end != '-' || pid <= 0 || pid == ::getpid()) continue;
    if (::kill(pid_t(pid), 0) == -1 && errno == ESRCH) {
      std::error_code ignored;
      std::filesystem::remove(it->path(), ignored);
    }
  }
}

// Where a write to `path` lands: the end of its chain of symbolic links.
std::filesystem::path write_target(const std::filesystem::path& path) {
  std::filesystem::path target = path;
  for (int hops = 0;; ++hops) {
    std::error_code ec;
    if (!std::filesystem::is_symlink(target, ec)) return target;
    if (hops == 40) fail("{}: cannot write: a symbolic link loop", path.string());
    const std::filesystem::path next = std::filesystem::read_symlink(target, ec);
    if (ec) fail("{}: cannot write: {}", path.string(), ec.message());
    target = next.is_absolute() ? next : target.parent_path() / next;
  }
}

// Bytes through to a file that is not replaced (a device, a FIFO).
void write_through(const std::filesystem::path& target, const std::filesystem::path& named, std::string_view contents) {
  const int fd = ::open(target.c_str(), O_WRONLY | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) fail("{}: cannot write: {}", named.string(), std::strerror(errno));
  std::size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = n < 0 ? errno : EIO;
      ::close(fd);
      fail("{}: write failed: {}", named.string(), std::strerror(e));
    }
    done += std::size_t(n);
  }
  if (::close(fd) != 0) fail("{}: write failed: {}", named.string(), std::strerror(errno));
}

enum class TargetKind { replace, write_through };

TargetKind check_target(const std::filesystem::path& path, const std::filesystem::path& target) {
  struct stat st {};
  if (::stat(target.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) fail("{}: cannot write: is a directory", path.string());
    return S_ISREG(st.st_mode) ? TargetKind::replace : TargetKind::write_through;
  }
  const std::filesystem::path folder = target.parent_path().empty() ? std::filesystem::path(".") : target.parent_path();
  if (const std::string what = [&] {
        struct stat f {};
        if (::stat(folder.c_str(), &f) != 0) return std::string(errno == ENOENT ? "does not exist" : std::strerror(errno));
        return S_ISDIR(f.st_mode) ? std::string() : std::string("is not a folder");
      }();
      !what.empty())
    fail("{}: cannot create: the folder '{}' {}", path.string(), folder.string(), what);
  return TargetKind::replace;
}

std::filesystem::path temporary_beside(const std::filesystem::path& target) {
  std::random_device entropy;
  return target.parent_path() / fmt::format(".{}.tmp-{}-{:08x}", target.filename().string(), ::getpid(), entropy());
}

}  // namespace

void write_atomically_with(const std::filesystem::path& path,
                           const std::function<void(const std::filesystem::path&)>& write) {
  const std::filesystem::path target = write_target(path);
  const TargetKind kind = check_target(path, target);
  std::filesystem::path temporary;
  if (kind == TargetKind::replace) {
    remove_stale_temporaries(target);
    temporary = temporary_beside(target);
  } else {
    std::random_device entropy;
    temporary = std::filesystem::temp_directory_path() / fmt::format("avmap-{}-{:08x}-{}", ::getpid(), entropy(), target.filename().string());
  }
  const CleanupOnSignal cleanup(temporary);
  try {
    write(temporary);
    if (kind == TargetKind::replace) {
      std::filesystem::rename(temporary, target);
    } else {
      const std::string bytes = read_file(temporary);
      std::filesystem::remove(temporary);
      write_through(target, path, bytes);
    }
  } catch (const std::filesystem::filesystem_error& e) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    fail("{}: cannot write: {}", path.string(), e.code().message());
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    throw;
  }
}

void write_file_atomically(const std::filesystem::path& path, std::string_view contents) {
  const std::filesystem::path target = write_target(path);
  if (check_target(path, target) == TargetKind::write_through) return write_through(target, path, contents);
  write_atomically_with(path, [&](const std::filesystem::path& temporary) {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) fail("{}: cannot create: {}", path.string(), std::strerror(errno));
    out.write(contents.data(), std::streamsize(contents.size()));
    out.flush();
    if (!out) fail("{}: write failed: {}", path.string(), std::strerror(errno));
    out.close();
    if (!out) fail("{}: write failed: {}", path.string(), std::strerror(errno));
  });
}

void write_files_atomically(const std::vector<std::pair<std::filesystem::path, std::string>>& files) {
  struct Pending {
    std::filesystem::path path, target, temporary;
    std::unique_ptr<CleanupOnSignal> cleanup;
  };
  std::vector<Pending> pending;
  auto remove_all = [&] {
    std::error_code ignored;
    for (const auto& p : pending)
      if (!p.temporary.empty()) std::filesystem::remove(p.temporary, ignored);
  };
  try {
    for (const auto& [path, contents] : files) {
      Pending p{path, write_target(path), {}, nullptr};
      if (check_target(path, p.target) == TargetKind::replace) {
        remove_stale_temporaries(p.target);
        p.temporary = temporary_beside(p.target);
        p.cleanup = std::make_unique<CleanupOnSignal>(p.temporary);
        pending.push_back(std::move(p));
        std::ofstream out(pending.back().temporary, std::ios::binary | std::ios::trunc);
        if (!out) fail("{}: cannot create: {}", path.string(), std::strerror(errno));
        out.write(contents.data(), std::streamsize(contents.size()));
        out.close();
        if (!out) fail("{}: write failed: {}", path.string(), std::strerror(errno));
      } else {
        pending.push_back(std::move(p));
      }
    }
    for (std::size_t i = 0; i < pending.size(); ++i) {
      Pending& p = pending[i];
      if (p.temporary.empty()) write_through(p.target, p.path, files[i].second);
      else std::filesystem::rename(p.temporary, p.target), p.temporary.clear();
    }
  } catch (const std::filesystem::filesystem_error& e) {
    remove_all();
    fail("{}: cannot write: {}", e.path1().string(), e.code().message());
  } catch (...) {
    remove_all();
    throw;
  }
}

void refuse_output_over_input(std::string_view who, const std::filesystem::path& output, const std::filesystem::path& input,
                              std::string_view what) {
  if (output.empty() || output == "-" || input.empty() || input == "-") return;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(input, ec)) return;
  if (std::filesystem::equivalent(output, input, ec) && !ec)
    fail("{}: the output {} is the input {} {}: it would be replaced", who, output.string(), what, input.string());
}

}  // namespace avmap::io
