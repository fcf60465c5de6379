// Small file helpers: whole-file reads and atomic writes.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace avmap::io {

// The whole file; throws avmap::Error naming it if it cannot be read.
std::string read_file(const std::filesystem::path& path);

// Writes `contents` to a temporary file beside `path` (".<name>.tmp-<pid>-…"),
// then renames it over `path`: readers see the old file or the whole new
// one, never a part. Temporary files of `path` whose writer was killed (its
// process is gone) are removed first.
void write_file_atomically(const std::filesystem::path& path, std::string_view contents);

// The same for a writer that needs a real file path (e.g. a library that
// opens the file itself): `write` is called with the temporary path.
void write_atomically_with(const std::filesystem::path& path,
                           const std::function<void(const std::filesystem::path&)>& write);

}  // namespace avmap::io
