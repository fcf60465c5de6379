#include "avmap/pipeline/front_end.hpp"

#include "avmap/features/vtln.hpp"
#include "avmap/io/audio.hpp"
#include "avmap/io/json_fields.hpp"
#include "avmap/kernels/error.hpp"

#include <cmath>

namespace avmap::pipeline {

void validate(const FrontEnd& f, std::string_view who) {
  const auto& a = f.audio;
  auto need = [&](bool ok, std::string_view setting, auto value, std::string_view rule) {
    if (!ok) fail("{}: {} = {} ({})", who, setting, value, rule);
  };
  need(std::isfinite(f.sample_rate) && f.sample_rate >= 1000.0 && f.sample_rate <= io::kMaxSampleRate, "sample rate", f.sample_rate,
       fmt::format("between 1000 and {} Hz", io::kMaxSampleRate));
  need(std::isfinite(a.framing.frame_rate) && a.framing.frame_rate >= 1.0 && a.framing.frame_rate <= f.sample_rate / 8,
       "frame rate", a.framing.frame_rate, "at least 1 per second and at most an eighth of the sample rate");
  need(std::isfinite(a.framing.window_hops) && a.framing.window_hops >= 0.5 && a.framing.window_hops <= 16.0, "window length in hops",
       a.framing.window_hops, "between 0.5 and 16");
  need(std::isfinite(a.framing.preemphasis) && a.framing.preemphasis >= 0.0 && a.framing.preemphasis < 1.0, "pre-emphasis",
       a.framing.preemphasis, "in [0, 1)");
  const Eigen::Index window = features::window_length(f.sample_rate, a.framing);
  need(window >= 8 && window <= (1 << 20), "analysis window", window, "8 to 2^20 samples (sample rate / frame rate × window hops)");
  need(a.order >= 1 && a.order <= 100 && a.order < window, "LPC order", a.order,
       fmt::format("between 1 and 100 and below the {}-sample window", window));
  need(a.mfcc.channels >= 1 && a.mfcc.channels <= 256, "MFCC channels", a.mfcc.channels, "between 1 and 256");
  need(a.mfcc.coefficients >= 1 && a.mfcc.coefficients <= a.mfcc.channels, "MFCC coefficients", a.mfcc.coefficients,
       "at least 1 and at most the channels");
  need(a.mfcc.lifter >= 0, "MFCC lifter", a.mfcc.lifter, "0 (off) or positive");
  need(std::isfinite(a.mfcc.floor) && a.mfcc.floor > 0.0, "MFCC floor", a.mfcc.floor, "positive");
  need(a.pcbf.bands >= 1 && a.pcbf.bands <= 64, "critical bands", a.pcbf.bands, "between 1 and 64");
  need(std::isfinite(a.pcbf.floor) && a.pcbf.floor > 0.0, "critical-band floor", a.pcbf.floor, "positive");
  for (auto [name, n] : {std::pair{"MFCC FFT length", a.mfcc.fft_length}, std::pair{"critical-band FFT length", a.pcbf.fft_length}})
    need(n == 0 || (n >= window && n <= (1 << 20) && (n & (n - 1)) == 0), name, n,
         fmt::format("0 (automatic) or a power of two of at least the {}-sample window", window));
  need(std::isfinite(a.pitch.min_f0) && a.pitch.min_f0 > 0.0, "lowest F0", a.pitch.min_f0, "positive");
  need(std::isfinite(a.pitch.max_f0) && a.pitch.max_f0 > a.pitch.min_f0 && a.pitch.max_f0 < f.sample_rate / 2, "highest F0",
       a.pitch.max_f0, "above the lowest and below half the sample rate");
  need(std::isfinite(a.pitch.threshold) && a.pitch.threshold > 0.0 && a.pitch.threshold < 1.0, "YIN threshold", a.pitch.threshold,
       "in (0, 1)");
  need(a.context >= 1 && a.context <= 100, "context offset", a.context, "between 1 and 100 frames");
  need(a.warp >= features::kMinWarp && a.warp <= features::kMaxWarp, "VTLN warp", a.warp,
       fmt::format("between {} and {}", features::kMinWarp, features::kMaxWarp));
}

nlohmann::json to_json(const FrontEnd& f) {
  const auto& a = f.audio;
  nlohmann::json j = {{"sample_rate", f.sample_rate},
          {"frame_rate", a.framing.frame_rate},
          {"window_hops", a.framing.window_hops},
          {"preemphasis", a.framing.preemphasis},
          {"hamming", a.framing.hamming},
          {"lpc_order", a.order},
          {"mfcc", {{"coefficients", a.mfcc.coefficients}, {"channels", a.mfcc.channels}, {"lifter", a.mfcc.lifter},
                    {"floor", a.mfcc.floor}, {"fft_length", a.mfcc.fft_length}}},
          {"pcbf", {{"bands", a.pcbf.bands}, {"floor", a.pcbf.floor}, {"fft_length", a.pcbf.fft_length}}},
          {"pitch", {{"min_f0", a.pitch.min_f0}, {"max_f0", a.pitch.max_f0}, {"threshold", a.pitch.threshold}}},
          {"context", a.context}};
  if (a.warp != 1.0) j["warp"] = a.warp;
  return j;
}

FrontEnd front_end_from_json(const nlohmann::json& j, std::string_view where) {
  FrontEnd f;
  auto& a = f.audio;
  try {
    f.sample_rate = io::number_field(j, "sample_rate", where);
    a.framing.frame_rate = io::number_field(j, "frame_rate", where);
    a.framing.window_hops = io::number_field(j, "window_hops", where);
    a.framing.preemphasis = io::number_field(j, "preemphasis", where);
    a.framing.hamming = j.at("hamming").get<bool>();
    a.order = io::int_field(j, "lpc_order", where, 1, 1000);
    const auto& m = j.at("mfcc");
    a.mfcc.coefficients = io::int_field(m, "coefficients", where, 1, 256);
    a.mfcc.channels = io::int_field(m, "channels", where, 1, 256);
    a.mfcc.lifter = io::int_field(m, "lifter", where, 0, 1 << 20);
    a.mfcc.floor = io::number_field(m, "floor", where);
    a.mfcc.fft_length = Eigen::Index(io::integer_field(m, "fft_length", where, 0, 1 << 20));
    const auto& p = j.at("pcbf");
    a.pcbf.bands = io::int_field(p, "bands", where, 1, 64);
    a.pcbf.floor = io::number_field(p, "floor", where);
    a.pcbf.fft_length = Eigen::Index(io::integer_field(p, "fft_length", where, 0, 1 << 20));
    const auto& pitch = j.at("pitch");
    a.pitch.min_f0 = io::number_field(pitch, "min_f0", where);
    a.pitch.max_f0 = io::number_field(pitch, "max_f0", where);
    a.pitch.threshold = io::number_field(pitch, "threshold", where);
    a.context = io::int_field(j, "context", where, 1, 100);
    if (j.contains("warp")) a.warp = io::number_field(j, "warp", where);
  } catch (const nlohmann::json::exception& e) {
    fail("{}: front-end settings are invalid: {}", where, e.what());
  }
  validate(f, where);
  return f;
}

std::string low_rate_warning(const FrontEnd& f, double rate, std::string_view source) {
  if (!(rate > 0.0) || rate >= f.sample_rate) return {};
  return fmt::format("{} is sampled at {:g} Hz, below the {:g} Hz analysis rate: upsampled, it has no content above {:g} Hz, and "
                     "predictions from it are poorer",
                     source, rate, f.sample_rate, rate / 2);
}

Eigen::Index frame_count(const FrontEnd& f, double seconds) {
  return features::frame_count(std::size_t(std::llround(seconds * f.sample_rate)), f.sample_rate, f.audio.framing.frame_rate);
}

namespace {
// The audio checked and at the analysis rate (resampled into `resampled` where it is not), and its frames.
std::pair<std::span<const double>, Eigen::Index> analysis_samples(const FrontEnd& f, const io::Audio& audio, std::string_view where,
                                                                  std::vector<double>& resampled) {
  if (audio.samples.empty()) fail("{}: the audio is empty", where);
  if (!(audio.sample_rate >= io::kMinSampleRate && audio.sample_rate <= io::kMaxSampleRate))
    fail("{}: sample rate {} Hz is outside {} Hz … {} Hz", where, audio.sample_rate, io::kMinSampleRate, io::kMaxSampleRate);
  for (std::size_t i = 0; i < audio.samples.size(); ++i)
    if (!std::isfinite(audio.samples[i]))
      fail("{}: sample {} ({:.3f} s) is NaN or infinite", where, i, double(i) / audio.sample_rate);
  std::span<const double> samples = audio.samples;
  if (audio.sample_rate != f.sample_rate) {
    resampled = io::resample(audio.samples, audio.sample_rate, f.sample_rate);
    samples = resampled;
  }
  if (samples.empty()) fail("{}: the audio is empty at {} Hz", where, f.sample_rate);
  return {samples, features::frame_count(samples.size(), f.sample_rate, f.audio.framing.frame_rate)};
}
}  // namespace

features::AudioFeatures extract_audio_features(const FrontEnd& f, const io::Audio& audio, std::string_view where) {
  std::vector<double> resampled;
  const auto [samples, frames] = analysis_samples(f, audio, where, resampled);
  return features::compute_audio_features(samples, f.sample_rate, frames, f.audio);
}

features::WarpableAudioFeatures warpable_audio_features(const FrontEnd& f, const io::Audio& audio, std::string_view where) {
  std::vector<double> resampled;
  const auto [samples, frames] = analysis_samples(f, audio, where, resampled);
  return features::WarpableAudioFeatures(samples, f.sample_rate, frames, f.audio);
}

const std::vector<std::string>& feature_set_names() {
  static const std::vector<std::string> names = {"pp", "lpc", "lsf", "mfcc", "pcbf", "comb", "lda"};
  return names;
}

void check_feature_set_name(std::string_view name, std::string_view who) {
  for (const auto& n : feature_set_names())
    if (n == name) return;
  fail("{}: unknown feature set '{}' (expected one of {})", who, name, fmt::join(feature_set_names(), ", "));
}

int feature_dims(const FrontEnd& f, std::string_view name, bool context, int lda_dims) {
  check_feature_set_name(name, "feature_dims");
  if (name == "lda") return lda_dims;
  const auto& a = f.audio;
  const int per_frame = name == "pp" ? 2 : name == "lpc" || name == "lsf" ? a.order : name == "mfcc" ? a.mfcc.coefficients
                      : name == "pcbf" ? a.pcbf.bands : 2 + 2 * a.order + a.mfcc.coefficients + a.pcbf.bands;
  return context ? 3 * per_frame : per_frame;
}

}  // namespace avmap::pipeline
