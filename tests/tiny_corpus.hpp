// A small generated corpus for pipeline tests that must not need the data
// folder: WAV recordings whose loudness and spectral tilt follow a hidden
// "mouth opening" trajectory, and marker-CSV motion of four lip markers that
// follows the same trajectory, with a manifest (csv format, with its layout).
#pragma once

#include "avmap/io/files.hpp"

#include <fmt/format.h>
#include <sndfile.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace avmap::test {

inline void write_wav(const std::filesystem::path& path, const std::vector<double>& samples, int rate) {
  SF_INFO info{};
  info.samplerate = rate;
  info.channels = 1;
  info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
  SNDFILE* file = sf_open(path.string().c_str(), SFM_WRITE, &info);
  if (!file) throw std::runtime_error("cannot write " + path.string());
  sf_writef_double(file, samples.data(), sf_count_t(samples.size()));
  sf_close(file);
}

// How speaker B (the odd utterances) differs from A: its markers in another
// sensor frame (scaled about the origin, then shifted), its voice louder or
// quieter, and every frequency of its voice scaled (a shorter vocal tract).
struct SpeakerDifference {
  double visual_scale = 1.0, visual_offset = 0.0, audio_gain = 1.0, audio_frequency_scale = 1.0;
};

// `count` utterances of `seconds` each (16 kHz audio, 100 Hz motion) under
// `dir`; returns the manifest's path. Utterances 0…count−3 are "train", the
// last two "test"; even ones are speaker A's, odd ones B's.
inline std::filesystem::path make_tiny_corpus(const std::filesystem::path& dir, int count = 6, double seconds = 1.5,
                                              std::uint64_t seed = 5, const SpeakerDifference& b = {}) {
  std::filesystem::create_directories(dir);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise;
  const int rate = 16000;
  const double motion_rate = 100.0;
  std::string utterances;
  for (int u = 0; u < count; ++u) {
    const std::string id = "utt" + std::to_string(u);
    const auto n = std::size_t(seconds * rate);
    // Mouth opening: a sum of slow sinusoids with random phases, in [0, 1].
    const double p1 = 6.0 * std::uniform_real_distribution<double>()(rng), p2 = 6.0 * std::uniform_real_distribution<double>()(rng);
    auto opening = [&](double t) { return 0.5 + 0.3 * std::sin(2 * std::numbers::pi * 2.1 * t + p1) + 0.2 * std::sin(2 * std::numbers::pi * 3.7 * t + p2); };
    const bool is_b = u % 2 == 1;
    const double gain = is_b ? b.audio_gain : 1.0, scale = is_b ? b.visual_scale : 1.0, offset = is_b ? b.visual_offset : 0.0;
    std::vector<double> audio(n);
    double phase = 0.0, previous = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double t = double(i) / rate, m = opening(t);
      phase += 2 * std::numbers::pi * (110.0 + 40.0 * m) * (is_b ? b.audio_frequency_scale : 1.0) / rate;
      // A buzz whose loudness and brightness grow with the opening, low-passed less when open.
      double buzz = 0.0;
      for (int h = 1; h <= 12; ++h) buzz += std::pow(0.35 + 0.5 * m, h) * std::sin(h * phase);
      const double x = 0.3 * m * buzz + 0.002 * noise(rng);
      audio[i] = gain * (0.6 * x + 0.4 * previous);
      previous = x;
    }
    write_wav(dir / (id + ".wav"), audio, rate);
    std::string csv = "UL_x,UL_y,LL_x,LL_y,LC_x,LC_y,RC_x,RC_y\n";
    const auto frames = std::size_t(seconds * motion_rate);
    for (std::size_t k = 0; k < frames; ++k) {
      const double m = opening(double(k) / motion_rate), e = 0.05;
      const double values[8] = {e * noise(rng), 5 + 6 * m + e * noise(rng), e * noise(rng), -5 - 6 * m + e * noise(rng),
                                25 - 3 * m + e * noise(rng), 1 + e * noise(rng), -25 + 3 * m + e * noise(rng), 1 + e * noise(rng)};
      for (int c = 0; c < 8; ++c) csv += fmt::format("{:.5f}{}", scale * values[c] + offset, c < 7 ? "," : "\n");
    }
    io::write_file_atomically(dir / (id + ".csv"), csv);
    utterances += fmt::format(R"({}{{"id": "{}", "audio": "{}.wav", "motion": "{}.csv", "speaker": "{}", "split": "{}"}})",
                              u ? ",\n    " : "", id, id, id, u % 2 ? "B" : "A", u < count - 2 ? "train" : "test");
  }
  const auto manifest = dir / "tiny.json";
  io::write_file_atomically(manifest, fmt::format(R"({{"name": "tiny", "motion_format": "csv", "motion_rate": {},
  "layout": {{"channels": ["UL_x", "UL_y", "LL_x", "LL_y", "LC_x", "LC_y", "RC_x", "RC_y"],
             "articulators": [{{"name": "MH", "plus": "UL_y", "minus": "LL_y"}}, {{"name": "MW", "plus": "LC_x", "minus": "RC_x"}}]}},
  "utterances": [{}]}}
)",
                                                  motion_rate, utterances));
  return manifest;
}

}  // namespace avmap::test
