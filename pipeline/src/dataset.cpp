#include "avmap/pipeline/dataset.hpp"

#include "avmap/pipeline/distributed.hpp"
#include "avmap/pipeline/rank_bytes.hpp"
#include "avmap/pipeline/feature_cache.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/hmm/threads.hpp"

#include <nlohmann/json.hpp>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <atomic>
#include <cstring>
#include <mutex>
#include <optional>

namespace avmap::pipeline {
namespace {

// Bump when the feature code changes what it computes, to invalidate caches.
constexpr int kFeatureVersion = 3;  // 3: per-frame front end (last-bit changes in MFCC, PCBF, log energy)

std::string settings_text(const Corpus& corpus, const FrontEnd& front_end) {
  nlohmann::json layout = {{"channels", corpus.layout.channels}};
  return nlohmann::json({{"version", kFeatureVersion},
                         {"format", corpus.motion_format},
                         {"motion_rate", corpus.motion_rate},
                         {"layout", layout},
                         {"front_end", to_json(front_end)}})
      .dump();
}

struct Loaded {
  UtteranceStreams streams;
  double audio_seconds = 0.0, motion_seconds = 0.0;
  double source_rate = 0.0;  // 0: unknown (a cache entry written before it was recorded)
};

Loaded compute(const Corpus& corpus, const Utterance& u, const FrontEnd& front_end, double tolerance) {
  const LoadedUtterance loaded = load_utterance(corpus, u, front_end.sample_rate, tolerance);
  Loaded out;
  out.audio_seconds = loaded.audio_seconds;
  out.motion_seconds = loaded.motion_seconds;
  out.source_rate = loaded.source_rate;
  UtteranceStreams& s = out.streams;
  s.audio = extract_audio_features(front_end, loaded.audio, u.id);
  const Eigen::Index frames = s.audio.pp.rows();
  const io::Motion motion = io::resample_motion(loaded.motion, front_end.audio.framing.frame_rate, frames);
  s.visual = select_channels(motion, corpus.layout.channels, u.id);
  return out;
}

// Contiguous shares of the utterances for `ranks` processes, balanced by the
// sizes of their audio and motion files (a stand-in for their frames).
std::vector<std::size_t> share_by_size(const std::vector<Utterance>& utterances, int ranks) {
  std::vector<double> bytes(utterances.size(), 1.0);
  for (std::size_t i = 0; i < utterances.size(); ++i) {
    std::error_code ec;
    for (const auto& p : {utterances[i].audio, utterances[i].motion})
      if (!p.empty()) {
        const auto n = std::filesystem::file_size(p, ec);
        if (!ec) bytes[i] += double(n);
      }
  }
  return balanced_shares(bytes, ranks);
}

// The results of utterances [first, last) as bytes, and back (rank_bytes.hpp).
using detail::put, detail::put_string, detail::put_matrix;

std::string pack(const std::vector<std::optional<UtteranceStreams>>& streams, const std::vector<std::string>& reasons,
                 const std::vector<std::string>& warnings, const std::vector<char>& hits, std::size_t first, std::size_t last) {
  std::string out;
  for (std::size_t i = first; i < last; ++i) {
    put_string(out, reasons[i]);
    put_string(out, warnings[i]);
    put(out, &hits[i], 1);
    const char ok = streams[i].has_value();
    put(out, &ok, 1);
    if (!ok) continue;
    const UtteranceStreams& s = *streams[i];
    put_string(out, s.id), put_string(out, s.speaker);
    for (const RowMatrix* m : {&s.audio.pp, &s.audio.lpc, &s.audio.lsf, &s.audio.mfcc, &s.audio.pcbf, &s.visual, &s.articulators})
      put_matrix(out, *m);
  }
  return out;
}

void unpack(const std::string& in, std::vector<std::optional<UtteranceStreams>>& streams, std::vector<std::string>& reasons,
            std::vector<std::string>& warnings, std::vector<char>& hits, std::size_t first, std::size_t last) {
  detail::ByteReader r{in, "dataset exchange"};
  for (std::size_t i = first; i < last; ++i) {
    reasons[i] = r.string();
    warnings[i] = r.string();
    r.get(&hits[i], 1);
    char ok = 0;
    r.get(&ok, 1);
    if (!ok) continue;
    UtteranceStreams s;
    s.id = r.string(), s.speaker = r.string();
    for (RowMatrix* m : {&s.audio.pp, &s.audio.lpc, &s.audio.lsf, &s.audio.mfcc, &s.audio.pcbf, &s.visual, &s.articulators})
      *m = r.matrix();
    streams[i] = std::move(s);
  }
}

}  // namespace

std::variant<CachedStreams, std::string> streams_from_cache_entry(std::map<std::string, RowMatrix> m, const Corpus& corpus,
                                                                  const FrontEnd& f) {
  const auto& a = f.audio;
  const std::pair<const char*, Eigen::Index> shapes[] = {{"pp", 2},
                                                         {"lpc", a.order},
                                                         {"lsf", a.order},
                                                         {"mfcc", a.mfcc.coefficients},
                                                         {"pcbf", a.pcbf.bands},
                                                         {"visual", Eigen::Index(corpus.layout.channels.size())}};
  Eigen::Index frames = -1;
  for (const auto& [name, columns] : shapes) {
    const auto it = m.find(name);
    if (it == m.end()) return fmt::format("no member '{}'", name);
    if (frames < 0) frames = it->second.rows();
    if (it->second.rows() != frames || it->second.cols() != columns || frames < 1)
      return fmt::format("member '{}' is {}×{}, expected {}×{}", name, it->second.rows(), it->second.cols(), frames, columns);
    if (!it->second.allFinite()) return fmt::format("member '{}' holds NaN or infinite values", name);
  }
  const auto d = m.find("durations");
  if (d == m.end() || d->second.size() != 2 || !d->second.allFinite() || !(d->second.minCoeff() >= 0.0) ||
      !(d->second.maxCoeff() < 1e7))
    return std::string("no valid member 'durations'");
  const Eigen::Index expected = frame_count(f, std::min(d->second(0, 0), d->second(0, 1)));
  if (frames != expected) return fmt::format("{} frames, but its durations make {}", frames, expected);
  CachedStreams out;
  if (const auto r = m.find("audio_rate"); r != m.end() && r->second.size() == 1 && std::isfinite(r->second(0, 0)) && r->second(0, 0) > 0.0)
    out.source_rate = r->second(0, 0);
  out.audio = {std::move(m["pp"]), std::move(m["lpc"]), std::move(m["lsf"]), std::move(m["mfcc"]), std::move(m["pcbf"])};
  out.visual = std::move(m["visual"]);
  out.audio_seconds = d->second(0, 0);
  out.motion_seconds = d->second(0, 1);
  return out;
}

std::vector<std::string> Dataset::ids() const {
  std::vector<std::string> out;
  for (const auto& u : utterances) out.push_back(u.id);
  return out;
}

std::vector<std::string> distinct_speakers(const std::vector<const Dataset*>& datasets) {
  std::vector<std::string> out;
  for (const Dataset* d : datasets)
    for (const auto& u : d->utterances)
      if (std::find(out.begin(), out.end(), u.speaker) == out.end()) out.push_back(u.speaker);
  return out;
}

std::vector<std::string> Dataset::speakers() const { return distinct_speakers({this}); }

Eigen::Index Dataset::frames() const {
  Eigen::Index n = 0;
  for (const auto& u : utterances) n += u.visual.rows();
  return n;
}

std::optional<std::string> too_short(const FrontEnd& front_end, Eigen::Index frames) {
  const int c = front_end.audio.context;
  if (frames > 2 * c) return std::nullopt;
  return fmt::format("too short: {} frames, the ±{}-frame context needs at least {}", frames, c, 2 * c + 1);
}

Dataset load_dataset(const Corpus& corpus, const std::vector<Utterance>& utterances, const DatasetOptions& o, std::string_view who) {
  validate(o.front_end, who);
  validate(corpus.layout, corpus.name);
  if (utterances.empty()) fail("{}: no utterances to load", who);
  if (!(o.policy.length_tolerance >= 0.0)) fail("{}: the length tolerance must be a non-negative number of seconds", who);
  std::unique_ptr<FeatureCache> cache;
  if (!o.cache.empty()) cache = std::make_unique<FeatureCache>(o.cache);
  const std::string settings = settings_text(corpus, o.front_end);
  const auto definitions = articulator_definitions(corpus.layout);

  std::vector<std::optional<UtteranceStreams>> streams(utterances.size());
  std::vector<std::string> reasons(utterances.size()), warnings(utterances.size());
  std::vector<char> hits(utterances.size(), 0);
  // The utterances this process computes: all, or its share of an MPI job.
  const bool distributed = o.processes && o.processes->distributed();
  const std::vector<std::size_t> share = distributed ? share_by_size(utterances, o.processes->size())
                                                     : std::vector<std::size_t>{0, utterances.size()};
  const int rank = distributed ? o.processes->rank() : 0;
  if (distributed) {
    // Every rank must select the same utterances of the same files (sizes stand in for the contents, which only
    // the ranks that extract them read) under the same settings.
    std::string selection = settings;
    for (const auto& u : utterances) {
      selection += '\n' + u.id;
      for (const auto& p : {u.audio, u.motion}) {
        std::error_code ec;
        selection += fmt::format(" {}", p.empty() ? std::uintmax_t(0) : std::filesystem::file_size(p, ec));
      }
    }
    o.processes->agree("the corpus selection", fnv1a(selection),
                       fmt::format("{}: {}, first {}", corpus.name, utterances.size() == 1 ? std::string("1 utterance") : fmt::format("{} utterances", utterances.size()),
                                   utterances.front().id));
  }
  const std::size_t first = share[std::size_t(rank)], last = share[std::size_t(rank + 1)];
  std::atomic<std::size_t> cached{0};
  std::size_t done = 0;
  std::mutex progress;
  tbb::task_arena arena(hmm::worker_threads(o.threads, who));
  arena.execute([&] {
    tbb::parallel_for(first, last, [&](std::size_t i) {
      const Utterance& u = utterances[i];
      try {
        Loaded loaded;
        bool hit = false;
        std::string key;
        if (cache) {
          key = FeatureCache::key({u.audio, u.motion}, settings);
          std::string problem;
          if (auto entry = cache->load(key, &problem)) {
            auto cached_streams = streams_from_cache_entry(std::move(*entry), corpus, o.front_end);
            if (auto* bad = std::get_if<std::string>(&cached_streams)) {
              problem = fmt::format("{}: {}", cache->path_of(key).string(), *bad);
            } else {
              auto& c = std::get<CachedStreams>(cached_streams);
              loaded.streams.audio = std::move(c.audio);
              loaded.streams.visual = std::move(c.visual);
              loaded.audio_seconds = c.audio_seconds;
              loaded.motion_seconds = c.motion_seconds;
              loaded.source_rate = c.source_rate;
              hit = true;
            }
          }
          if (!problem.empty()) warnings[i] = fmt::format("damaged feature-cache entry for {} ({}); recomputed", u.id, problem);
        }
        if (hit) {
          ++cached;
          hits[i] = 1;
          if (auto mismatch = duration_mismatch(u, loaded.audio_seconds, loaded.motion_seconds, o.policy.length_tolerance))
            fail("{}: {}", u.id, *mismatch);
        } else {
          loaded = compute(corpus, u, o.front_end, o.policy.length_tolerance);
          if (cache) {
            RowMatrix durations(1, 2);
            durations << loaded.audio_seconds, loaded.motion_seconds;
            const auto& a = loaded.streams.audio;
            cache->store(key, {{"pp", a.pp}, {"lpc", a.lpc}, {"lsf", a.lsf}, {"mfcc", a.mfcc}, {"pcbf", a.pcbf},
                               {"visual", loaded.streams.visual}, {"durations", durations},
                               {"audio_rate", RowMatrix::Constant(1, 1, loaded.source_rate)}});
          }
        }
        UtteranceStreams& s = loaded.streams;
        if (auto reason = too_short(o.front_end, s.visual.rows())) fail("{}: {}", u.id, *reason);
        if (const std::string low = low_rate_warning(o.front_end, loaded.source_rate, u.audio.empty() ? u.motion.string() : u.audio.string());
            !low.empty())
          warnings[i] += (warnings[i].empty() ? "" : "\n") + low;
        s.id = u.id;
        s.speaker = u.speaker;
        s.articulators = features::articulators(s.visual, definitions);
        streams[i] = std::move(s);
      } catch (const Error& e) {
        std::string_view reason = e.what();
        const std::string prefix = u.id + ": ";
        if (reason.substr(0, prefix.size()) == prefix) reason.remove_prefix(prefix.size());
        reasons[i] = reason;
      }
      if (o.on_progress) {
        std::lock_guard lock(progress);
        o.on_progress({++done, last - first, cached.load()});
      }
    });
  });
  if (distributed) {
    // Every rank's results, in rank order (= utterance order).
    const std::vector<std::string> parts = o.processes->allgather(pack(streams, reasons, warnings, hits, first, last));
    for (int r = 0; r < o.processes->size(); ++r)
      if (r != rank) unpack(parts[std::size_t(r)], streams, reasons, warnings, hits, share[std::size_t(r)], share[std::size_t(r + 1)]);
  }

  Dataset d;
  d.from_cache = std::size_t(std::count(hits.begin(), hits.end(), 1));
  for (std::size_t i = 0; i < utterances.size(); ++i) {
    for (std::size_t at = 0; at < warnings[i].size();) {  // one line each
      const std::size_t end = std::min(warnings[i].find('\n', at), warnings[i].size());
      d.warnings.push_back(warnings[i].substr(at, end - at));
      at = end + 1;
    }
    if (streams[i]) d.utterances.push_back(std::move(*streams[i]));
    else d.skipped.push_back({utterances[i].id, reasons[i]});
  }
  auto listing = [&] {
    std::string text;
    for (const auto& s : d.skipped) text += fmt::format("{}{}: {}", text.empty() ? "" : "; ", s.id, s.reason);
    return text;
  };
  if (d.utterances.empty())
    fail("{}: {} usable: {}", who, utterances.size() == 1 ? "the utterance is not" : fmt::format("none of the {} utterances is", utterances.size()), listing());
  if (o.policy.strict && !d.skipped.empty())
    fail("{}: {} of {} unusable (strict corpus policy): {}", who, d.skipped.size(), utterances.size() == 1 ? "1 utterance" : fmt::format("{} utterances", utterances.size()), listing());
  return d;
}

}  // namespace avmap::pipeline
