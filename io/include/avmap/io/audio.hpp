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
// not audio, or holds a NaN or infinite sample. Channels are averaged.
Audio read_audio(const std::filesystem::path& path);

// read_audio, then resample to `sample_rate` if it differs.
Audio read_audio(const std::filesystem::path& path, double sample_rate);

// Band-limited resampling (soxr, SOXR_VHQ). Output length round(n·to/from).
std::vector<double> resample(std::span<const double> samples, double from_rate, double to_rate);

}  // namespace avmap::io
