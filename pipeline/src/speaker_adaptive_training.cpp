#include "avmap/pipeline/speaker_adaptive_training.hpp"

#include "avmap/kernels/error.hpp"

#include <fmt/format.h>

#include <map>

namespace avmap::pipeline {

void validate(const SatOptions& o, std::string_view who) {
  if (o.rounds < 0 || o.rounds > 100) fail("{}: speaker-adaptive training rounds must be 0…100, got {}", who, o.rounds);
  hmm::CmllrOptions c;
  c.max_iterations = o.max_iterations;
  c.tolerance = o.tolerance;
  hmm::validate(c, 1, who);
}

namespace {
// The speakers in order of first appearance, and each one's sequences.
std::vector<std::string> speaker_order(const std::vector<std::string>& speakers, std::map<std::string, std::vector<std::size_t>>* of) {
  std::vector<std::string> order;
  std::map<std::string, std::vector<std::size_t>> local;
  auto& groups = of ? *of : local;
  for (std::size_t i = 0; i < speakers.size(); ++i) {
    auto [it, fresh] = groups.try_emplace(speakers[i]);
    if (fresh) order.push_back(speakers[i]);
    it->second.push_back(i);
  }
  return order;
}
}  // namespace

void check_sat(const SatOptions& o, const std::vector<std::string>& speakers) {
  validate(o, "train --sat");
  const std::vector<std::string> order = speaker_order(speakers, nullptr);
  if (o.rounds > 0 && order.size() < 2)
    fail("train --sat: speaker-adaptive training pools several speakers; the training set has {} ({})", order.size(),
         fmt::join(order, ", "));
}

hmm::CrossModalHmm speaker_adaptive_training(hmm::CrossModalHmm mapper, const std::vector<RowMatrix>& audio,
                                             const std::vector<std::string>& speakers, const SatOptions& o, int threads,
                                             const Retrain& retrain, std::vector<SatSpeaker>* last) {
  check_sat(o, speakers);
  if (audio.size() != speakers.size()) fail("speaker_adaptive_training: {} sequences, {} speakers", audio.size(), speakers.size());
  std::map<std::string, std::vector<std::size_t>> of;
  const std::vector<std::string> order = speaker_order(speakers, &of);
  hmm::CmllrOptions c;
  c.form = o.form;
  c.max_iterations = o.max_iterations;
  c.tolerance = o.tolerance;
  c.threads = threads;
  for (int round = 0; round < o.rounds; ++round) {
    std::vector<RowMatrix> transformed(audio.size());
    if (last) last->clear();
    for (const std::string& s : order) {
      std::vector<RowMatrix> own;
      for (std::size_t i : of[s]) own.push_back(audio[i]);
      const hmm::SequenceSet data = hmm::SequenceSet::concatenate(own, "train --sat");
      const hmm::CmllrResult r = hmm::estimate_cmllr(mapper.audio, data, c);
      for (std::size_t i : of[s]) transformed[i] = r.transform.apply(audio[i]);
      const double n = double(data.total_frames());
      if (last) last->push_back({s, long(n), r.log_likelihoods.front() / n, r.log_likelihoods.back() / n});
    }
    mapper = retrain(mapper, hmm::SequenceSet::concatenate(transformed, "train --sat"));
  }
  return mapper;
}

}  // namespace avmap::pipeline
