// Speaker-adaptive training (pipeline/speaker_adaptive_training.hpp): two tiny-corpus speakers whose voices
// differ by a gain (a shift of every PCBF log energy). The canonical mapper explains the training speakers
// better, each through its own transform, than the plainly pooled one does through its best transforms;
// the bundle records the rounds and round-trips; one speaker is refused. (At a gain of 0.2 the pooled
// model gives each speaker its own states, CMLLR's EM stays at the identity, and SAT changes nothing: the
// local optimum SAT starts from.)
#include "avmap/pipeline/av_model_file.hpp"

#include "test_support.hpp"
#include "tiny_corpus.hpp"
#include "tiny_model.hpp"

#include <catch2/catch.hpp>
#include <fmt/format.h>
#include <unistd.h>

using namespace avmap;
using namespace avmap::pipeline;

namespace {

// Σ over the speakers of the log-likelihood of their input under `model`'s audio HMM at their best
// CMLLR transform (the SAT objective), per frame.
double transformed_likelihood(const AvModel& model, const Dataset& data, const SatOptions& sat) {
  double total = 0.0;
  long frames = 0;
  for (const std::string& s : data.speakers()) {
    std::vector<RowMatrix> own;
    for (const auto& u : data.utterances)
      if (u.speaker == s) own.push_back(model.audio_vectors(u.audio));
    const hmm::SequenceSet set = hmm::SequenceSet::concatenate(own, "test");
    hmm::CmllrOptions c;
    c.form = sat.form;
    c.max_iterations = sat.max_iterations;
    total += hmm::estimate_cmllr(model.mapper.audio, set, c).log_likelihoods.back();
    frames += long(set.total_frames());
  }
  return total / double(frames);
}

}  // namespace

TEST_CASE("speaker-adaptive training gives a canonical mapper that explains each speaker better through its transform",
          "[pipeline][sat][adaptation]") {
  test::SpeakerDifference b;
  b.audio_gain = 0.5;
  const Corpus corpus = load_manifest(test::make_tiny_corpus(test::temp_dir(fmt::format("sat_{}", ::getpid())), 10, 1.5, 7, b));
  const DatasetOptions data;
  const Dataset train = load_dataset(corpus, corpus.select("train"), data, "test");
  REQUIRE(train.speakers().size() == 2);
  AvModelOptions o = test::tiny_model_options("pcbf", hmm::MappingMethod::lms);
  const AvModel pooled = train_av_model(train, corpus, data, o);
  o.sat.rounds = 2;
  const AvModel sat = train_av_model(train, corpus, data, o);
  CHECK(pooled.sat.rounds == 0);
  CHECK(pooled.sat_speakers.empty());
  CHECK(sat.sat == o.sat);
  REQUIRE(sat.sat_speakers.size() == 2);
  long frames = 0;
  for (const SatSpeaker& s : sat.sat_speakers) {
    CAPTURE(s.speaker);
    CHECK(s.log_likelihood_after >= s.log_likelihood_before);
    frames += s.frames;
  }
  CHECK(frames == train.frames());
  CHECK(sat.sat_speakers[0].speaker == "A");
  CHECK(transformed_likelihood(sat, train, o.sat) > transformed_likelihood(pooled, train, o.sat));
  // The bundle records the training and round-trips bit for bit.
  const auto path = test::temp_dir(fmt::format("sat_{}", ::getpid())) / "sat.npz";
  save_av_model(path, sat);
  const AvModel back = load_av_model(path);
  CHECK(back.sat == sat.sat);
  CHECK(back.sat_speakers == sat.sat_speakers);
  const Dataset test = load_dataset(corpus, corpus.select("test"), data, "test");
  for (const auto& u : test.utterances) CHECK(back.predict(u.audio).components == sat.predict(u.audio).components);
  // One speaker has nothing to pool.
  const Dataset one = load_dataset(corpus, corpus.select("train", {"A"}), data, "test");
  CHECK_THROWS_WITH(train_av_model(one, corpus, data, o), Catch::Contains("pools several speakers; the training set has 1 (A)"));
  o.sat.rounds = -1;
  CHECK_THROWS_WITH(train_av_model(train, corpus, data, o), Catch::Contains("rounds must be 0…100"));
}
