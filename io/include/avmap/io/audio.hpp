// Audio input: any file libsndfile reads (WAV, FLAC, AIFF, …), mixed down to
// mono, resampled with soxr (very-high-quality preset) when asked.
#pragma once

#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace avmap::io {

struct Audio {
  std::vector<double> samples;  // mono, full scale ±1
  double sample_rate = 0.0;     // Hz
  double seconds() const noexcept { return sample_rate > 0 ? double(samples.size()) / sample_rate : 0.0; }
};

// Throws avmap::Error naming the file if it is missing, unreadable, empty,
// not audio, at a sample rate outside [kMinSampleRate, kMaxSampleRate], or
// holds a NaN or infinite sample. Channels are averaged.
inline constexpr int kMinSampleRate = 100;
inline constexpr int kMaxSampleRate = 1000000;
Audio read_audio(const std::filesystem::path& path);

// read_audio, then resample to `sample_rate` if it differs.
Audio read_audio(const std::filesystem::path& path, double sample_rate);

// Band-limited resampling (soxr, SOXR_VHQ). Output length round(n·to/from)
// (empty when that is 0). The same arithmetic as a Resampler fed the samples
// in any chunks.
std::vector<double> resample(std::span<const double> samples, double from_rate, double to_rate);

// soxr's streaming resampler (SOXR_VHQ): samples in, in chunks of any size,
// and out as soon as soxr has them; its output does not depend on the
// chunking (tests/io). The last samples come out at finish().
class Resampler {
 public:
  Resampler(double from_rate, double to_rate);
  ~Resampler();
  Resampler(const Resampler&) = delete;
  Resampler& operator=(const Resampler&) = delete;
  // Appends what soxr has ready to `out`.
  void push(std::span<const double> samples, std::vector<double>& out);
  // The end of the input: the rest into `out`.
  void finish(std::vector<double>& out);
  // How many output samples are held back inside soxr now (its filters'
  // delay once it is running).
  double delay() const;

 private:
  struct Impl;
  Impl* impl_;
};

// Audio as it arrives, in chunks: a file libsndfile reads (a path, or a
// descriptor such as standard input carrying a WAV), or raw 16-bit
// little-endian PCM on a descriptor at a given rate. Channels are averaged
// as read_audio does, so a file read in chunks gives read_audio's samples.
class AudioSource {
 public:
  static AudioSource open_file(const std::filesystem::path& path);
  static AudioSource open_descriptor(int fd, std::string name);  // libsndfile reads the header
  static AudioSource open_raw(int fd, std::string name, double sample_rate, int channels = 1);
  AudioSource(AudioSource&&) noexcept;
  ~AudioSource();

  double sample_rate() const noexcept { return rate_; }
  const std::string& name() const noexcept { return name_; }
  // Up to out.size() mono samples, as many as have arrived (blocking until
  // one has); 0 at the end. Throws naming the source on a read error or a
  // NaN or infinite sample.
  std::size_t read(std::span<double> out);

 private:
  AudioSource() = default;
  std::string name_;
  double rate_ = 0.0;
  int channels_ = 1;
  int fd_ = -1;             // raw PCM
  void* file_ = nullptr;    // SNDFILE*
  std::size_t read_so_far_ = 0;
  std::vector<double> interleaved_;
  std::vector<unsigned char> bytes_;  // raw: a partial frame kept between reads
  bool checked_magic_ = false;        // raw: the start was checked for a container's header
};

}  // namespace avmap::io
