#include "avmap/pipeline/vtln_training.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/adaptation.hpp"
#include "avmap/pipeline/av_model.hpp"

#include <fmt/format.h>

#include <map>
#include <set>

namespace avmap::pipeline {

std::vector<SpeakerWarp> training_warps(const Corpus& corpus, const std::vector<Utterance>& utterances, const Dataset& unwarped,
                                        const DatasetOptions& data, const AvModelOptions& model, const VtlnTrainingOptions& o) {
  const std::vector<std::string> speakers = unwarped.speakers();
  if (speakers.size() < 2)
    fail("train --vtln: warping the training speakers pools several; the training set has {} ({})", speakers.size(),
         fmt::join(speakers, ", "));
  std::set<std::string> usable;
  for (const auto& u : unwarped.utterances) usable.insert(u.id);
  AdaptationOptions a;
  a.vtln = true;
  a.method = AdaptationMethod::none;
  a.warp_low = o.warp_low, a.warp_high = o.warp_high, a.warp_step = o.warp_step;
  a.threads = model.mapper.training.threads;
  // The reference voice: the first speaker's mapper.
  Dataset first;
  for (const auto& u : unwarped.utterances)
    if (u.speaker == speakers.front()) first.utterances.push_back(u);
  const AvModel reference = train_av_model(first, corpus, data, model);
  std::vector<SpeakerWarp> out = {{speakers.front(), 1.0, long(first.frames()), 0.0, 0.0}};
  for (const std::string& s : speakers) {
    if (s == speakers.front()) continue;
    std::vector<Recording> recordings;
    for (const Utterance& u : utterances)
      if (u.speaker == s && usable.count(u.id)) recordings.push_back(utterance_recording(corpus, u));
    const AudioAdaptation r = adapt_to_recordings(reference, recordings, a, s);
    out.push_back({s, r.warp, r.frames, r.log_likelihood_before, r.log_likelihood_after});
  }
  return out;
}

Dataset warped_dataset(const Corpus& corpus, const std::vector<Utterance>& utterances, const DatasetOptions& data,
                       const std::vector<SpeakerWarp>& warps, std::string_view who) {
  std::map<std::string, std::size_t> position;
  for (std::size_t i = 0; i < utterances.size(); ++i) position[utterances[i].id] = i;
  std::vector<std::optional<UtteranceStreams>> streams(utterances.size());
  std::vector<std::optional<SkippedUtterance>> skipped(utterances.size());
  Dataset out;
  for (const SpeakerWarp& w : warps) {
    std::vector<Utterance> own;
    for (const Utterance& u : utterances)
      if (u.speaker == w.speaker) own.push_back(u);
    if (own.empty()) continue;
    DatasetOptions d = data;
    d.front_end.audio.warp = w.warp;
    Dataset part = load_dataset(corpus, own, d, who);
    for (auto& u : part.utterances) streams[position.at(u.id)] = std::move(u);
    for (auto& s : part.skipped) skipped[position.at(s.id)] = std::move(s);
    out.warnings.insert(out.warnings.end(), part.warnings.begin(), part.warnings.end());
    out.from_cache += part.from_cache;
  }
  for (std::size_t i = 0; i < utterances.size(); ++i) {
    if (streams[i]) out.utterances.push_back(std::move(*streams[i]));
    if (skipped[i]) out.skipped.push_back(std::move(*skipped[i]));
  }
  return out;
}

}  // namespace avmap::pipeline
