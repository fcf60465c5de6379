#include "avmap/pipeline/dataset.hpp"

#include "avmap/features/visual.hpp"
#include "avmap/pipeline/feature_cache.hpp"
#include "avmap/kernels/error.hpp"

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <tbb/info.h>

namespace avmap::pipeline {
namespace {

// Bump when the feature code changes what it computes, to invalidate caches.
constexpr int kFeatureVersion = 1;

std::string settings_text(const Corpus& corpus, const DatasetOptions& o) {
  const auto& a = o.audio;
  return nlohmann::json({{"version", kFeatureVersion},
                         {"format", corpus.motion_format},
                         {"sample_rate", o.sample_rate},
                         {"frame_rate", a.framing.frame_rate},
                         {"window_hops", a.framing.window_hops},
                         {"preemphasis", a.framing.preemphasis},
                         {"order", a.order},
                         {"mfcc", {a.mfcc.coefficients, a.mfcc.channels, a.mfcc.lifter, a.mfcc.floor}},
                         {"pcbf", {a.pcbf.bands, a.pcbf.floor}},
                         {"pitch", {a.pitch.min_f0, a.pitch.max_f0, a.pitch.threshold}},
                         {"tolerance", o.tolerance}})
      .dump();
}

UtteranceStreams compute(const Corpus& corpus, const Utterance& u, const DatasetOptions& o) {
  const LoadedUtterance loaded = load_utterance(corpus, u, o.sample_rate, o.tolerance);
  const double rate = o.audio.framing.frame_rate;
  const Eigen::Index frames = features::frame_count(loaded.audio.samples.size(), loaded.audio.sample_rate, rate);
  UtteranceStreams s;
  s.id = u.id;
  s.audio = features::compute_audio_features(loaded.audio.samples, loaded.audio.sample_rate, frames, o.audio);
  const io::Motion motion = io::resample_motion(loaded.motion, rate, frames);
  const VisualLayout layout = visual_layout(corpus.motion_format);
  s.visual = select_channels(motion, layout.channels, u.id);
  std::vector<features::ArticulatorDefinition> defs;
  for (const auto& a : layout.articulators) defs.push_back({a.name, motion.channel(a.plus, u.id), motion.channel(a.minus, u.id)});
  s.articulators = features::articulators(motion.samples, defs);
  return s;
}

}  // namespace

std::vector<UtteranceStreams> load_streams(const Corpus& corpus, const std::vector<Utterance>& utterances,
                                           const DatasetOptions& o) {
  std::vector<UtteranceStreams> out(utterances.size());
  std::unique_ptr<FeatureCache> cache;
  if (!o.cache.empty()) cache = std::make_unique<FeatureCache>(o.cache);
  const std::string settings = settings_text(corpus, o);
  tbb::task_arena arena(o.threads > 0 ? o.threads : tbb::info::default_concurrency());
  arena.execute([&] {
    tbb::parallel_for(std::size_t(0), utterances.size(), [&](std::size_t i) {
      const Utterance& u = utterances[i];
      std::string key;
      if (cache) {
        key = FeatureCache::key({u.audio, u.motion}, settings);
        if (auto hit = cache->load(key)) {
          auto& m = *hit;
          if (m.count("pp") && m.count("lpc") && m.count("lsf") && m.count("mfcc") && m.count("pcbf") && m.count("visual") &&
              m.count("articulators")) {
            out[i] = {u.id, {m["pp"], m["lpc"], m["lsf"], m["mfcc"], m["pcbf"]}, m["visual"], m["articulators"]};
            return;
          }
        }
      }
      out[i] = compute(corpus, u, o);
      if (cache)
        cache->store(key, {{"pp", out[i].audio.pp}, {"lpc", out[i].audio.lpc}, {"lsf", out[i].audio.lsf},
                           {"mfcc", out[i].audio.mfcc}, {"pcbf", out[i].audio.pcbf}, {"visual", out[i].visual},
                           {"articulators", out[i].articulators}});
    });
  });
  return out;
}

}  // namespace avmap::pipeline
