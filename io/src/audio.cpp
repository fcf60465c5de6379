#include "avmap/io/audio.hpp"

#include "avmap/kernels/error.hpp"

#include <sndfile.h>
#include <soxr.h>

#include <cmath>
#include <memory>

namespace avmap::io {

Audio read_audio(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) fail("{}: no such file", name);
  SF_INFO info{};
  std::unique_ptr<SNDFILE, int (*)(SNDFILE*)> file(sf_open(name.c_str(), SFM_READ, &info), &sf_close);
  if (!file) fail("{}: not a readable audio file: {}", name, sf_strerror(nullptr));
  if (info.channels < 1) fail("{}: no audio channels", name);
  if (info.samplerate < kMinSampleRate || info.samplerate > kMaxSampleRate)
    fail("{}: sample rate {} Hz is outside {} Hz … {} Hz", name, info.samplerate, kMinSampleRate, kMaxSampleRate);
  if (info.channels > 1024) fail("{}: {} channels (at most 1024)", name, info.channels);
  if (info.frames < 1) fail("{}: the audio is empty", name);
  std::vector<double> interleaved(std::size_t(info.frames) * std::size_t(info.channels));
  const sf_count_t got = sf_readf_double(file.get(), interleaved.data(), info.frames);
  if (got < 1) fail("{}: no audio frames could be read: {}", name, sf_strerror(file.get()));
  Audio audio;
  audio.sample_rate = info.samplerate;
  audio.samples.resize(std::size_t(got));
  for (sf_count_t i = 0; i < got; ++i) {
    double sum = 0.0;
    for (int c = 0; c < info.channels; ++c) sum += interleaved[std::size_t(i) * std::size_t(info.channels) + std::size_t(c)];
    audio.samples[std::size_t(i)] = sum / info.channels;
    if (!std::isfinite(audio.samples[std::size_t(i)]))
      fail("{}: sample {} ({:.3f} s) is NaN or infinite", name, i, double(i) / info.samplerate);
  }
  return audio;
}

Audio read_audio(const std::filesystem::path& path, double sample_rate) {
  Audio audio = read_audio(path);
  if (audio.sample_rate != sample_rate) {
    audio.samples = resample(audio.samples, audio.sample_rate, sample_rate);
    audio.sample_rate = sample_rate;
  }
  return audio;
}

std::vector<double> resample(std::span<const double> samples, double from_rate, double to_rate) {
  if (!(from_rate > 0.0 && to_rate > 0.0 && std::isfinite(from_rate) && std::isfinite(to_rate)))
    fail("resample: sample rates must be positive and finite ({} → {})", from_rate, to_rate);
  if (from_rate == to_rate) return {samples.begin(), samples.end()};
  const std::size_t out_length = std::size_t(std::llround(double(samples.size()) * to_rate / from_rate));
  if (out_length == 0 || samples.empty()) return {};  // soxr needs an output buffer
  std::vector<double> out(out_length);
  const soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT64_I, SOXR_FLOAT64_I);
  const soxr_quality_spec_t quality = soxr_quality_spec(SOXR_VHQ, 0);
  std::size_t done = 0;
  const soxr_error_t error = soxr_oneshot(from_rate, to_rate, 1, samples.data(), samples.size(), nullptr, out.data(),
                                          out.size(), &done, &io, &quality, nullptr);
  if (error) fail("resample: soxr failed: {}", error);
  out.resize(done);
  out.resize(out_length, 0.0);  // soxr may deliver a few samples short at the very end
  return out;
}

}  // namespace avmap::io
