#include "avmap/pipeline/corpus_check.hpp"

#include "avmap/pipeline/dataset.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/hmm/threads.hpp"

#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>

namespace avmap::pipeline {
namespace {

UtteranceCheck check_one(const Corpus& corpus, const Utterance& u, const FrontEnd& front_end, double tolerance) {
  UtteranceCheck c;
  c.id = u.id;
  c.speaker = u.speaker;
  c.split = u.split;
  auto fatal = [&](std::string m) { c.problems.push_back({true, std::move(m)}); };
  auto warning = [&](std::string m) { c.problems.push_back({false, std::move(m)}); };
  // Audio.
  std::optional<io::Audio> audio;
  try {
    audio = read_utterance_audio(corpus, u);
    c.audio_seconds = audio->seconds();
    c.audio_rate = audio->sample_rate;
  } catch (const Error& e) {
    fatal(e.what());
  }
  // Motion, and the layout's channels in it.
  std::optional<io::Motion> motion;
  try {
    motion = read_motion(corpus, u);
    c.motion_seconds = motion->seconds();
    c.motion_rate = motion->rate;
    select_channels(*motion, corpus.layout.channels, u.motion.string());
  } catch (const Error& e) {
    fatal(e.what());
  }
  if (audio) {
    if (const std::string low = low_rate_warning(front_end, audio->sample_rate, "the audio"); !low.empty()) warning(low);
    const auto n = double(audio->samples.size());
    const auto clipped = std::count_if(audio->samples.begin(), audio->samples.end(), [](double x) { return std::abs(x) >= 0.999; });
    if (double(clipped) > 1e-3 * n) warning(fmt::format("{:.2f}% of the audio samples are at full scale (clipped)", 100.0 * double(clipped) / n));
    double energy = 0.0;
    for (double x : audio->samples) energy += x * x;
    if (!(energy / n > 1e-10)) warning("the audio is silent");
  }
  if (motion) {
    if (motion->interpolated > 0)
      warning(fmt::format("{} motion samples are missing and interpolated ({:.1f}% of the samples)", motion->interpolated,
                          100.0 * double(motion->interpolated) / double(motion->samples.size())));
    if (motion->rate < front_end.audio.framing.frame_rate)
      warning(fmt::format("motion at {:g} Hz is interpolated to {:g} frames/s", motion->rate, front_end.audio.framing.frame_rate));
  }
  if (audio && motion) {
    if (auto mismatch = duration_mismatch(u, c.audio_seconds, c.motion_seconds, tolerance)) fatal(*mismatch);
    c.frames = frame_count(front_end, std::min(c.audio_seconds, c.motion_seconds));
    if (auto reason = too_short(front_end, c.frames)) fatal(*reason);
  }
  return c;
}

}  // namespace

bool UtteranceCheck::usable() const {
  return std::none_of(problems.begin(), problems.end(), [](const Problem& p) { return p.fatal; });
}

std::vector<UtteranceCheck> check_utterances(const Corpus& corpus, const std::vector<Utterance>& utterances, const FrontEnd& front_end,
                                             double length_tolerance, int threads) {
  validate(front_end, "corpus scan");
  std::vector<UtteranceCheck> out(utterances.size());
  tbb::task_arena arena(hmm::worker_threads(threads, "corpus scan"));
  arena.execute([&] {
    tbb::parallel_for(std::size_t(0), utterances.size(),
                      [&](std::size_t i) { out[i] = check_one(corpus, utterances[i], front_end, length_tolerance); });
  });
  return out;
}

}  // namespace avmap::pipeline
