// One utterance of a corpus read: its motion and audio, at a common rate
// and cut to a common length (corpus.hpp).
#include "avmap/pipeline/corpus.hpp"

#include "avmap/io/audio.hpp"
#include "avmap/kernels/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace avmap::pipeline {
namespace {

// MVIEW files carry their audio; an utterance without an audio path (or
// naming the motion file itself) uses it.
bool uses_embedded_audio(const Corpus& c, const Utterance& u) {
  return c.motion_format == "mview" && (u.audio.empty() || u.audio == u.motion);
}

}  // namespace

io::Motion read_motion(const Corpus& corpus, const Utterance& u, io::Audio* embedded_audio) {
  const std::string& f = corpus.motion_format;
  if (f == "stem-e2va") return io::read_stem_e2va(u.motion);
  if (f == "mview") return io::read_mview(u.motion, embedded_audio);
  if (f == "mocha") return io::read_mocha_ema(u.motion);
  if (f == "xrmb") return io::read_xrmb(u.motion);
  if (f == "csv") return io::read_marker_csv(u.motion, corpus.motion_rate);
  fail("{}: unknown motion format '{}'", u.id, f);
}

io::Audio read_utterance_audio(const Corpus& corpus, const Utterance& u) {
  if (!uses_embedded_audio(corpus, u)) return io::read_audio(u.audio);
  io::Audio embedded;
  io::read_mview(u.motion, &embedded);
  if (embedded.samples.empty()) fail("{}: the MVIEW file holds no AUDIO signal", u.motion.string());
  return embedded;
}

std::optional<std::string> duration_mismatch(const Utterance& u, double a, double m, double tolerance) {
  if (std::abs(a - m) <= tolerance) return std::nullopt;
  return fmt::format("audio {} lasts {:.3f} s but motion {} lasts {:.3f} s (difference {:.3f} s, tolerance {:.3f} s)",
                     u.audio.empty() ? u.motion.string() : u.audio.string(), a, u.motion.string(), m, std::abs(a - m), tolerance);
}

LoadedUtterance load_utterance(const Corpus& corpus, const Utterance& u, double audio_rate, double tolerance) {
  LoadedUtterance out;
  io::Audio embedded;
  out.motion = read_motion(corpus, u, corpus.motion_format == "mview" ? &embedded : nullptr);
  if (uses_embedded_audio(corpus, u)) {
    if (embedded.samples.empty()) fail("{}: no audio (the MVIEW file {} holds no AUDIO signal)", u.id, u.motion.string());
    out.audio = std::move(embedded);
  } else {
    out.audio = io::read_audio(u.audio);
  }
  out.source_rate = out.audio.sample_rate;
  if (audio_rate > 0.0 && out.audio.sample_rate != audio_rate) {
    out.audio.samples = io::resample(out.audio.samples, out.audio.sample_rate, audio_rate);
    out.audio.sample_rate = audio_rate;
  }
  out.audio_seconds = out.audio.seconds();
  out.motion_seconds = out.motion.seconds();
  if (auto mismatch = duration_mismatch(u, out.audio_seconds, out.motion_seconds, tolerance)) fail("{}: {}", u.id, *mismatch);
  // Align deterministically: both start at 0 and are cut to the shorter.
  const double seconds = std::min(out.audio_seconds, out.motion_seconds);
  out.audio.samples.resize(std::size_t(std::llround(seconds * out.audio.sample_rate)));
  const auto motion_frames = std::min<Eigen::Index>(out.motion.samples.rows(), Eigen::Index(std::llround(seconds * out.motion.rate)));
  out.motion.samples.conservativeResize(std::max<Eigen::Index>(motion_frames, 1), Eigen::NoChange);
  return out;
}

RowMatrix select_channels(const io::Motion& motion, const std::vector<std::string>& names, std::string_view where) {
  RowMatrix out(motion.samples.rows(), Eigen::Index(names.size()));
  for (std::size_t i = 0; i < names.size(); ++i) out.col(Eigen::Index(i)) = motion.samples.col(motion.channel(names[i], where));
  return out;
}

}  // namespace avmap::pipeline
