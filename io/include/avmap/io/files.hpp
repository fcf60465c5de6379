// Small file helpers: input checks, whole-file reads, atomic writes, and the
// temporary files and child processes that a signal must not leave behind.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace avmap::io {

// What `path` is when it is not a regular file (or a symbolic link to one),
// as a message fragment: "no such file", "is a directory", "is a FIFO (a named
// pipe), not a regular file", "is a character device, not a regular file",
// "is a symbolic link loop", "permission denied", …; empty for a regular file.
std::string not_a_regular_file(const std::filesystem::path& path);
// Throws avmap::Error "<name>: <what>" (name: the path when empty) unless
// `path` is a regular file.
void require_regular_file(const std::filesystem::path& path, std::string_view name = {});

// The whole file; throws avmap::Error naming it if it is not a regular file
// or cannot be read.
std::string read_file(const std::filesystem::path& path);

// Writes `contents` to a temporary file beside `path` (".<name>.tmp-<pid>-…"),
// then renames it over `path`: readers see the old file or the whole new
// one, never a part. Temporary files of `path` whose writer was killed (its
// process is gone) are removed first. A symbolic link is followed (its
// target is replaced, the link stays); a target that exists and is not a
// regular file (a character device such as /dev/null, a FIFO, a socket) is
// written through, never replaced; a folder, or a missing parent folder, is
// an error naming it. Every write and the final flush are checked.
void write_file_atomically(const std::filesystem::path& path, std::string_view contents);

// The same for a writer that needs a real file path (e.g. a library that
// opens the file itself): `write` is called with the temporary path (for a
// non-regular target: a temporary file in the system's temporary folder,
// whose bytes are then written through to the target).
void write_atomically_with(const std::filesystem::path& path,
                           const std::function<void(const std::filesystem::path&)>& write);

// Several files, all or none: each is written to a temporary file beside it
// first; only when every one was written are they renamed into place (a
// failure removes the temporaries and throws). Each target is as for
// write_file_atomically (links followed, devices written through).
void write_files_atomically(const std::vector<std::pair<std::filesystem::path, std::string>>& files);

// Whether `output` names the same file as `input` (both existing, by device
// and inode, so links and other spellings count); throws avmap::Error
// "<who>: the output <output> is the input <what> <input>" when it does.
void refuse_output_over_input(std::string_view who, const std::filesystem::path& output, const std::filesystem::path& input,
                              std::string_view what = "file");

// Temporary files and child processes that SIGINT, SIGTERM, SIGHUP or SIGQUIT
// must not leave behind: while an object lives, its path is removed (or its
// process killed) by the signal handler before the signal ends the program
// as it would have. The handlers are installed on first use.
class CleanupOnSignal {
 public:
  explicit CleanupOnSignal(const std::filesystem::path& path);  // a file to remove
  explicit CleanupOnSignal(int child_pid);                       // a process to SIGKILL
  CleanupOnSignal(const CleanupOnSignal&) = delete;
  CleanupOnSignal& operator=(const CleanupOnSignal&) = delete;
  ~CleanupOnSignal();

 private:
  int slot_ = -1;
};

}  // namespace avmap::io
