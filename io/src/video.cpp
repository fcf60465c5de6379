#include "avmap/io/video.hpp"

#include "avmap/kernels/error.hpp"

#include <fmt/format.h>
#include <sndfile.h>

#include <algorithm>
#include <chrono>
#include <thread>
#include <poll.h>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <spawn.h>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace avmap::io {

std::optional<std::filesystem::path> find_program(std::string_view name) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) continue;
    const std::filesystem::path candidate = std::filesystem::path(dir) / std::string(name);
    if (::access(candidate.c_str(), X_OK) == 0 && std::filesystem::is_regular_file(candidate)) return candidate;
  }
  return std::nullopt;
}

std::filesystem::path ffmpeg_program(std::string_view who) {
  if (auto found = find_program("ffmpeg")) return *found;
  fail("{}: ffmpeg was not found on PATH (Debian: apt-get install ffmpeg; scripts/install-deps.sh installs it)", who);
}

void write_wav(const std::filesystem::path& path, const Audio& audio) {
  if (!(audio.sample_rate > 0.0) || audio.sample_rate > 1e7) fail("{}: cannot write audio at {} Hz", path.string(), audio.sample_rate);
  SF_INFO info{};
  info.samplerate = int(std::lround(audio.sample_rate));
  info.channels = 1;
  info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  if (!f) fail("{}: cannot write: {}", path.string(), sf_strerror(nullptr));
  // Full scale ±1, clipped (sndfile scales doubles by 32767 with this option).
  sf_command(f, SFC_SET_CLIPPING, nullptr, SF_TRUE);
  const auto n = sf_count_t(audio.samples.size());
  const bool ok = sf_write_double(f, audio.samples.data(), n) == n;
  const int closed = sf_close(f);
  if (!ok || closed != 0) fail("{}: writing the audio failed", path.string());
}

VideoFormat video_format(const std::filesystem::path& path) {
  std::string e = path.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (e == ".mp4") return VideoFormat::mp4;
  if (e == ".gif") return VideoFormat::gif;
  if (e == ".png") return VideoFormat::png;
  fail("{}: unknown video file type '{}' (.mp4, .gif or .png)", path.string(), e);
}

namespace {

std::vector<std::string> ffmpeg_arguments(const std::filesystem::path& ffmpeg, const std::filesystem::path& path, const VideoOptions& o) {
  std::vector<std::string> a = {ffmpeg.string(), "-nostdin", "-hide_banner", "-loglevel", "error", "-y",
                                "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", fmt::format("{}x{}", o.width, o.height),
                                "-framerate", fmt::format("{:.10g}", o.frame_rate), "-i", "pipe:0"};
  const bool sound = o.format == VideoFormat::mp4 && !o.audio.empty();
  // "file:" and an absolute path: a name such as "12:30.mp4" is not taken for a protocol.
  auto file_url = [](const std::filesystem::path& p) { return "file:" + std::filesystem::absolute(p).string(); };
  if (sound) a.insert(a.end(), {"-i", file_url(o.audio)});
  std::string filters = o.filters;
  switch (o.format) {
    case VideoFormat::mp4:
      if (!filters.empty()) a.insert(a.end(), {"-vf", filters});
      a.insert(a.end(), {"-map", "0:v:0"});
      if (sound) a.insert(a.end(), {"-map", "1:a:0", "-c:a", "aac", "-b:a", "128k"});
      a.insert(a.end(), {"-c:v", "libx264", "-preset", "veryfast", "-crf", "18", "-pix_fmt", "yuv420p", "-movflags", "+faststart",
                         "-f", "mp4"});
      break;
    case VideoFormat::gif:
      filters += std::string(filters.empty() ? "" : ",") + "split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse";
      a.insert(a.end(), {"-filter_complex", filters, "-loop", "0", "-f", "gif"});
      break;
    case VideoFormat::png:
      if (!filters.empty()) a.insert(a.end(), {"-vf", filters});
      a.insert(a.end(), {"-frames:v", "1", "-c:v", "png", "-f", "image2", "-update", "1"});
      break;
  }
  a.push_back(file_url(path));
  return a;
}

std::string tail_of(const std::filesystem::path& log) {
  std::ifstream in(log);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  if (text.size() > 600) text = "…" + text.substr(text.size() - 600);
  return text;
}

// Seconds ffmpeg may take to accept a frame or to finish after its input closed before it counts as
// hung (AVMAP_FFMPEG_TIMEOUT overrides it, for tests).
int ffmpeg_timeout_seconds() {
  if (const char* v = std::getenv("AVMAP_FFMPEG_TIMEOUT")) {
    const int s = std::atoi(v);
    if (s >= 1) return s;
  }
  return 300;
}

}  // namespace

VideoWriter::VideoWriter(const std::filesystem::path& path, const VideoOptions& options)
    : path_(path), name_(options.name.empty() ? path.string() : options.name), options_(options) {
  if (options.width < 1 || options.height < 1 || options.width > 8192 || options.height > 8192)
    fail("{}: video size {}×{} out of range", name_, options.width, options.height);
  if (options.format == VideoFormat::mp4 && (options.width % 2 || options.height % 2))
    fail("{}: an mp4 needs even sizes, got {}×{}", name_, options.width, options.height);
  if (!(options.frame_rate > 0.0 && options.frame_rate <= 1000.0)) fail("{}: frame rate {} out of range", name_, options.frame_rate);
  const std::filesystem::path ffmpeg = ffmpeg_program(name_);
  log_ = path.parent_path() / (path.filename().string() + ".ffmpeg-log");
  const std::vector<std::string> args = ffmpeg_arguments(ffmpeg, path, options);
  std::vector<char*> argv;
  for (const auto& s : args) argv.push_back(const_cast<char*>(s.c_str()));
  argv.push_back(nullptr);

  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) fail("{}: cannot make a pipe for ffmpeg: {}", name_, std::strerror(errno));
  log_cleanup_ = std::make_unique<CleanupOnSignal>(log_);
  const int log = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (log < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    fail("{}: cannot write {}: {}", name_, log_.string(), std::strerror(errno));
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[0], 0);
  posix_spawn_file_actions_adddup2(&actions, log, 1);
  posix_spawn_file_actions_adddup2(&actions, log, 2);
  pid_t pid = -1;
  const int rc = ::posix_spawn(&pid, ffmpeg.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(fds[0]);
  ::close(log);
  if (rc != 0) {
    ::close(fds[1]);
    std::filesystem::remove(log_);
    fail("{}: cannot start {}: {}", name_, ffmpeg.string(), std::strerror(rc));
  }
  pid_ = pid;
  pid_cleanup_ = std::make_unique<CleanupOnSignal>(pid);
  input_ = fds[1];
  // Our end does not block, so that a frame ffmpeg does not take is noticed within the time limit (poll in write()).
  ::fcntl(input_, F_SETFL, ::fcntl(input_, F_GETFL) | O_NONBLOCK);
  // A write to an ffmpeg that has stopped must be an error, not SIGPIPE.
  std::signal(SIGPIPE, SIG_IGN);
}

VideoWriter::~VideoWriter() {
  if (input_ >= 0) ::close(input_);
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);  // an unfinished video is abandoned: nothing of ffmpeg's output is kept
    int status = 0;
    while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
  }
  std::error_code ec;
  if (!log_.empty()) std::filesystem::remove(log_, ec);
}

// Closes ffmpeg's input and waits for it: "" when it succeeded, else how it
// ended and the end of its messages.
std::string VideoWriter::stop() {
  if (input_ >= 0) ::close(input_);
  input_ = -1;
  int status = 0;
  bool hung = false;
  if (pid_ > 0) {
    // Bounded: a hung ffmpeg is killed, not waited for.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(ffmpeg_timeout_seconds());
    for (;;) {
      const pid_t done = ::waitpid(pid_, &status, WNOHANG);
      if (done == pid_ || (done < 0 && errno != EINTR)) break;
      if (std::chrono::steady_clock::now() >= until) {
        hung = true;
        ::kill(pid_, SIGKILL);
        while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
        }
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  pid_ = -1;
  pid_cleanup_.reset();
  const std::string log = tail_of(log_);
  std::error_code ec;
  std::filesystem::remove(log_, ec);
  log_.clear();
  log_cleanup_.reset();
  if (hung) return fmt::format("no end {} s after its last frame; killed", ffmpeg_timeout_seconds());
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return {};
  const std::string how = WIFEXITED(status) ? fmt::format("exit status {}", WEXITSTATUS(status))
                                            : fmt::format("signal {}", WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  return log.empty() ? how : fmt::format("{}: {}", how, log);
}

void VideoWriter::write(std::span<const std::uint8_t> rgb) {
  if (rgb.size() != std::size_t(options_.width) * std::size_t(options_.height) * 3)
    fail("{}: a frame of {} bytes, expected {}×{}×3", name_, rgb.size(), options_.width, options_.height);
  if (input_ < 0) fail("{}: the video is already finished", name_);
  const std::uint8_t* p = rgb.data();
  std::size_t left = rgb.size();
  while (left > 0) {
    pollfd ready{input_, POLLOUT, 0};
    const int polled = ::poll(&ready, 1, 1000 * ffmpeg_timeout_seconds());
    if (polled < 0 && errno == EINTR) continue;
    if (polled == 0) {
      ::kill(pid_, SIGKILL);
      fail("{}: ffmpeg took no frame for {} s ({})", name_, ffmpeg_timeout_seconds(), stop());
    }
    const ssize_t n = ::write(input_, p, left);
    if (n < 0 && (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK)) continue;
    if (n <= 0) fail("{}: ffmpeg stopped reading frames ({})", name_, stop());
    p += n;
    left -= std::size_t(n);
  }
}

void VideoWriter::finish() {
  if (input_ < 0) fail("{}: the video is already finished", name_);
  if (const std::string problem = stop(); !problem.empty()) fail("{}: ffmpeg failed ({})", name_, problem);
}

}  // namespace avmap::io
