// Audio input: any file libsndfile reads (WAV, FLAC, AIFF, …), mixed down to
// mono, resampled with soxr (very-high-quality preset) when asked.
#pragma once

#include <filesystem>
#include <span>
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
// (empty when that is 0).
std::vector<double> resample(std::span<const double> samples, double from_rate, double to_rate);

}  // namespace avmap::io
