#include "mapper_setup.hpp"

#include "avmap/hmm/sample.hpp"
#include "random_model.hpp"

#include <map>
#include <memory>
#include <random>
#include <tuple>

namespace avmap::bench {
namespace {

hmm::SequenceSet sample_set(const hmm::GmmHmm& truth, int sequences, int length, int first, int count, std::mt19937_64& rng) {
  RowMatrix frames(Eigen::Index(sequences) * length, count);
  for (int s = 0; s < sequences; ++s)
    frames.middleRows(Eigen::Index(s) * length, length) = hmm::sample(truth, length, rng).frames.middleCols(first, count);
  return hmm::SequenceSet(std::move(frames), std::vector<Eigen::Index>(std::size_t(sequences), length));
}

}  // namespace

const hmm::CrossModalHmm& MapperSetup::of(hmm::MappingMethod method) const {
  switch (method) {
    case hmm::MappingMethod::rhmm: return rhmm;
    case hmm::MappingMethod::lms: return lms;
    case hmm::MappingMethod::hmmi: return hmmi;
    case hmm::MappingMethod::lms_mlpg: return lms_mlpg;
    case hmm::MappingMethod::hmmi_mlpg: return hmmi_mlpg;
  }
  return hmmi;
}

const MapperSetup& mapper_setup(int audio_dim, int n, int m) {
  static std::map<std::tuple<int, int, int>, std::unique_ptr<MapperSetup>> cache;
  auto& slot = cache[{audio_dim, n, m}];
  if (slot) return *slot;
  std::mt19937_64 rng(std::uint64_t(audio_dim * 100 + n * 10 + m));
  const int d = audio_dim + kVisualDims;
  const hmm::GmmHmm truth = random_model(n, m, d, 1.5, rng);
  std::mt19937_64 a_rng(1), v_rng(1);  // same draws for both streams: frame-synchronous pairs
  const hmm::SequenceSet train_audio = sample_set(truth, 240, 180, 0, audio_dim, a_rng);
  const hmm::SequenceSet train_visual = sample_set(truth, 240, 180, audio_dim, kVisualDims, v_rng);
  auto s = std::make_unique<MapperSetup>();
  hmm::MapperOptions o;
  o.states = n;
  o.mixtures = m;
  o.training.max_iterations = 10;
  o.training.tolerance = 0.0;
  o.method = hmm::MappingMethod::rhmm;
  s->rhmm = train_mapper(train_audio, train_visual, o);
  o.method = hmm::MappingMethod::lms;
  s->lms = train_mapper(train_audio, train_visual, o);
  s->hmmi = s->lms;
  s->hmmi.method = hmm::MappingMethod::hmmi;
  o.method = hmm::MappingMethod::lms_mlpg;
  s->lms_mlpg = train_mapper(train_audio, train_visual, o);
  s->hmmi_mlpg = s->lms_mlpg;
  s->hmmi_mlpg.method = hmm::MappingMethod::hmmi_mlpg;
  std::mt19937_64 test_rng(2);
  s->test_audio = sample_set(truth, 15, 180, 0, audio_dim, test_rng);
  s->lms_outputs = s->lms.synthesize(s->test_audio, 1);
  slot = std::move(s);
  return *slot;
}

}  // namespace avmap::bench
