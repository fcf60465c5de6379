// Video and image files through Debian's ffmpeg program: raw RGB frames are
// piped into it, which encodes them (H.264 in MP4 with the audio muxed in as
// AAC, GIF, or one PNG image).
#pragma once

#include "avmap/io/audio.hpp"
#include "avmap/io/files.hpp"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace avmap::io {

// `name` on $PATH (the first executable match), or nothing.
std::optional<std::filesystem::path> find_program(std::string_view name);
// ffmpeg on $PATH; throws avmap::Error naming `who` (and how to install it) when there is none.
std::filesystem::path ffmpeg_program(std::string_view who);

// 16-bit PCM WAV (libsndfile); throws avmap::Error naming the file.
void write_wav(const std::filesystem::path& path, const Audio& audio);

enum class VideoFormat { mp4, gif, png };
// From the file name's extension (.mp4, .gif, .png); throws naming `path`.
VideoFormat video_format(const std::filesystem::path& path);

struct VideoOptions {
  int width = 0, height = 0;  // even sizes for mp4 (4:2:0)
  double frame_rate = 0.0;
  VideoFormat format = VideoFormat::mp4;
  std::filesystem::path audio;  // WAV muxed into an mp4 (ignored otherwise); empty: no sound
  std::string filters;          // an ffmpeg filter chain applied to the frames (-vf), e.g. drawtext captions
  std::string name;             // what messages call the video (the final name of a temporary file); default: the path
};

// Starts ffmpeg writing `path` (the caller's temporary file: the format comes
// from the options, not the name). A frame ffmpeg does not take, or an end
// it does not reach, within 300 s (AVMAP_FFMPEG_TIMEOUT seconds) is a hung
// ffmpeg: it is killed and the write fails. SIGINT/SIGTERM kill it and
// remove its log (io::CleanupOnSignal). Throws avmap::Error naming `path` when
// ffmpeg is missing or cannot be started. The destructor of an unfinished
// writer stops ffmpeg and leaves `path` to the caller to remove.
class VideoWriter {
 public:
  VideoWriter(const std::filesystem::path& path, const VideoOptions& options);
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;
  ~VideoWriter();

  // One frame, width × height × 3 bytes, rows top to bottom.
  void write(std::span<const std::uint8_t> rgb);
  // Closes the input and waits; throws with the end of ffmpeg's messages
  // when it failed.
  void finish();

 private:
  std::string stop();

  std::filesystem::path path_, log_;
  std::string name_;
  VideoOptions options_;
  int input_ = -1;  // ffmpeg's standard input
  int pid_ = -1;
  std::unique_ptr<CleanupOnSignal> log_cleanup_, pid_cleanup_;  // a signal removes the log and kills ffmpeg
};

}  // namespace avmap::io
