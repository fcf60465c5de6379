#include "avmap/io/audio.hpp"
#include "avmap/io/files.hpp"

#include "avmap/kernels/error.hpp"

#include <sndfile.h>
#include <soxr.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>

#include <unistd.h>

namespace avmap::io {
namespace {

// What every reader checks of a header; a pipe's length is not known.
void check_info(const SF_INFO& info, const std::string& name, bool pipe) {
  if (info.channels < 1) fail("{}: no audio channels", name);
  if (info.samplerate < kMinSampleRate || info.samplerate > kMaxSampleRate)
    fail("{}: sample rate {} Hz is outside {} Hz … {} Hz", name, info.samplerate, kMinSampleRate, kMaxSampleRate);
  if (info.channels > 1024) fail("{}: {} channels (at most 1024)", name, info.channels);
  if (!pipe && info.frames < 1) fail("{}: the audio is empty", name);
}

}  // namespace

Audio read_audio(const std::filesystem::path& path) {
  // The whole file through the chunked reader: one way to open, check and mix down, and nothing
  // allocated for frames the header claims but the file does not hold.
  AudioSource source = AudioSource::open_file(path);
  Audio audio;
  audio.sample_rate = source.sample_rate();
  std::vector<double> chunk(std::size_t(1) << 16);
  for (std::size_t n; (n = source.read(chunk)) > 0;) audio.samples.insert(audio.samples.end(), chunk.begin(), chunk.begin() + std::ptrdiff_t(n));
  if (audio.samples.empty()) fail("{}: no audio frames could be read", source.name());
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

struct Resampler::Impl {
  soxr_t soxr = nullptr;
  std::vector<double> buffer = std::vector<double>(1 << 14);
};

Resampler::Resampler(double from_rate, double to_rate) : impl_(new Impl) {
  if (!(from_rate > 0.0 && to_rate > 0.0 && std::isfinite(from_rate) && std::isfinite(to_rate))) {
    delete impl_;
    fail("resample: sample rates must be positive and finite ({} → {})", from_rate, to_rate);
  }
  const soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT64_I, SOXR_FLOAT64_I);
  const soxr_quality_spec_t quality = soxr_quality_spec(SOXR_VHQ, 0);
  soxr_error_t error = nullptr;
  impl_->soxr = soxr_create(from_rate, to_rate, 1, &error, &io, &quality, nullptr);
  if (error || !impl_->soxr) {
    const std::string why = error ? error : "no resampler";
    delete impl_;
    fail("resample: soxr failed: {}", why);
  }
}

Resampler::~Resampler() {
  soxr_delete(impl_->soxr);
  delete impl_;
}

void Resampler::push(std::span<const double> samples, std::vector<double>& out) {
  std::size_t at = 0;
  do {
    std::size_t used = 0, made = 0;
    const soxr_error_t error = soxr_process(impl_->soxr, samples.data() + at, samples.size() - at, &used, impl_->buffer.data(),
                                            impl_->buffer.size(), &made);
    if (error) fail("resample: soxr failed: {}", error);
    out.insert(out.end(), impl_->buffer.begin(), impl_->buffer.begin() + std::ptrdiff_t(made));
    at += used;
    if (used == 0 && made == 0) break;
  } while (at < samples.size());
}

void Resampler::finish(std::vector<double>& out) {
  for (;;) {
    std::size_t made = 0;
    const soxr_error_t error = soxr_process(impl_->soxr, nullptr, 0, nullptr, impl_->buffer.data(), impl_->buffer.size(), &made);
    if (error) fail("resample: soxr failed: {}", error);
    if (made == 0) return;
    out.insert(out.end(), impl_->buffer.begin(), impl_->buffer.begin() + std::ptrdiff_t(made));
  }
}

double Resampler::delay() const { return soxr_delay(impl_->soxr); }

std::vector<double> resample(std::span<const double> samples, double from_rate, double to_rate) {
  if (!(from_rate > 0.0 && to_rate > 0.0 && std::isfinite(from_rate) && std::isfinite(to_rate)))
    fail("resample: sample rates must be positive and finite ({} → {})", from_rate, to_rate);
  if (from_rate == to_rate) return {samples.begin(), samples.end()};
  const std::size_t out_length = std::size_t(std::llround(double(samples.size()) * to_rate / from_rate));
  if (out_length == 0 || samples.empty()) return {};
  std::vector<double> out;
  out.reserve(out_length + 64);
  Resampler resampler(from_rate, to_rate);
  resampler.push(samples, out);
  resampler.finish(out);
  out.resize(out_length, 0.0);  // soxr may deliver a few samples short at the very end
  return out;
}

// ---------------------------------------------------------------------------
AudioSource::AudioSource(AudioSource&& o) noexcept
    : name_(std::move(o.name_)), rate_(o.rate_), channels_(o.channels_), fd_(o.fd_), file_(o.file_), read_so_far_(o.read_so_far_),
      interleaved_(std::move(o.interleaved_)), bytes_(std::move(o.bytes_)) {
  o.file_ = nullptr;
  o.fd_ = -1;
}

AudioSource::~AudioSource() {
  if (file_) sf_close(static_cast<SNDFILE*>(file_));
}

AudioSource AudioSource::open_file(const std::filesystem::path& path) {
  require_regular_file(path);
  AudioSource source;
  source.name_ = path.string();
  SF_INFO info{};
  source.file_ = sf_open(source.name_.c_str(), SFM_READ, &info);
  if (!source.file_) fail("{}: not a readable audio file: {}", source.name_, sf_strerror(nullptr));
  check_info(info, source.name_, false);
  source.rate_ = info.samplerate;
  source.channels_ = info.channels;
  return source;
}

AudioSource AudioSource::open_descriptor(int fd, std::string name) {
  AudioSource source;
  source.name_ = std::move(name);
  SF_INFO info{};
  source.file_ = sf_open_fd(fd, SFM_READ, &info, 0);
  if (!source.file_) fail("{}: not readable as audio (for raw PCM give its rate): {}", source.name_, sf_strerror(nullptr));
  check_info(info, source.name_, true);
  source.rate_ = info.samplerate;
  source.channels_ = info.channels;
  return source;
}

AudioSource AudioSource::open_raw(int fd, std::string name, double sample_rate, int channels) {
  if (!(sample_rate >= kMinSampleRate && sample_rate <= kMaxSampleRate))
    fail("{}: sample rate {} Hz is outside {} Hz … {} Hz", name, sample_rate, kMinSampleRate, kMaxSampleRate);
  if (channels < 1 || channels > 1024) fail("{}: {} channels (1 to 1024)", name, channels);
  AudioSource source;
  source.name_ = std::move(name);
  source.fd_ = fd;
  source.rate_ = sample_rate;
  source.channels_ = channels;
  return source;
}

std::size_t AudioSource::read(std::span<double> out) {
  if (out.empty()) return 0;
  const auto channels = std::size_t(channels_);
  std::size_t got = 0;
  if (file_) {
    interleaved_.resize(out.size() * channels);
    const sf_count_t n = sf_readf_double(static_cast<SNDFILE*>(file_), interleaved_.data(), sf_count_t(out.size()));
    if (n < 0) fail("{}: read error: {}", name_, sf_strerror(static_cast<SNDFILE*>(file_)));
    got = std::size_t(n);
  } else {
    // Whole frames of 16-bit little-endian PCM; a partial frame waits for the next read.
    const std::size_t frame_bytes = 2 * channels;
    std::size_t have = bytes_.size();
    bytes_.resize(std::max(out.size() * frame_bytes, std::size_t(4)));
    // Raw PCM has no header: a container's magic at the start means a file, whose header would be decoded as samples.
    const bool at_start = read_so_far_ == 0 && !checked_magic_;
    while (have < frame_bytes || (at_start && have < 4)) {
      const ssize_t n = ::read(fd_, bytes_.data() + have, bytes_.size() - have);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) fail("{}: read error: {}", name_, std::strerror(errno));
      if (n == 0) {
        if (have >= frame_bytes) break;
        if (have > 0) fail("{}: the input ends inside a sample frame ({} of {} bytes)", name_, have, frame_bytes);
        bytes_.clear();
        return 0;
      }
      have += std::size_t(n);
    }
    if (at_start && have >= 4) {
      checked_magic_ = true;
      const std::string_view magic(reinterpret_cast<const char*>(bytes_.data()), 4);
      for (const auto& [m, what] : {std::pair{"RIFF", "a WAV (RIFF) header"}, std::pair{"RF64", "an RF64 (WAV) header"},
                                    std::pair{"FORM", "an AIFF (FORM) header"}, std::pair{"fLaC", "a FLAC header"},
                                    std::pair{"OggS", "an Ogg header"}})
        if (magic == m)
          fail("{}: the input starts with {}, not raw PCM: leave out --rate and --channels, and the header gives them", name_, what);
    }
    got = std::min(have / frame_bytes, out.size());
    interleaved_.resize(got * channels);
    for (std::size_t i = 0; i < got * channels; ++i) {
      const auto v = std::int16_t(std::uint16_t(bytes_[2 * i]) | std::uint16_t(bytes_[2 * i + 1]) << 8);
      interleaved_[i] = double(v) / 32768.0;
    }
    const std::size_t rest = have - got * frame_bytes;
    std::memmove(bytes_.data(), bytes_.data() + got * frame_bytes, rest);
    bytes_.resize(rest);
  }
  for (std::size_t i = 0; i < got; ++i) {
    double sum = 0.0;
    for (std::size_t c = 0; c < channels; ++c) sum += interleaved_[i * channels + c];
    out[i] = sum / double(channels_);
    if (!std::isfinite(out[i]))
      fail("{}: sample {} ({:.3f} s) is NaN or infinite", name_, read_so_far_ + i, double(read_so_far_ + i) / rate_);
  }
  read_so_far_ += got;
  return got;
}

}  // namespace avmap::io
