// Pooled training with the training speakers warped (pipeline/vtln_training.hpp): two tiny-corpus speakers,
// B's voice with every frequency 1.15 times A's. Under A's model (the reference voice) B's warp is about that
// factor; the warped dataset reads each speaker at its warp, in the selection's order.
#include "avmap/pipeline/av_model.hpp"

#include "test_support.hpp"
#include "tiny_corpus.hpp"
#include "tiny_model.hpp"

#include <catch2/catch.hpp>
#include <fmt/format.h>
#include <unistd.h>

using namespace avmap;
using namespace avmap::pipeline;

TEST_CASE("a training speaker's warp to the reference speaker is their voices' frequency ratio", "[pipeline][vtln]") {
  test::SpeakerDifference b;
  b.audio_frequency_scale = 1.15;
  const Corpus corpus = load_manifest(test::make_tiny_corpus(test::temp_dir(fmt::format("vtln_training_{}", ::getpid())), 10, 1.5, 9, b));
  const DatasetOptions data;
  const std::vector<Utterance> selection = corpus.select("train");
  const Dataset train = load_dataset(corpus, selection, data, "test");
  const AvModelOptions options = test::tiny_model_options("mfcc", hmm::MappingMethod::lms);
  const std::vector<SpeakerWarp> warps = training_warps(corpus, selection, train, data, options, {true, 0.80, 1.30, 0.01});
  REQUIRE(warps.size() == 2);
  CHECK(warps[0].speaker == "A");
  CHECK(warps[1].speaker == "B");
  CAPTURE(warps[0].warp, warps[1].warp);
  CHECK(warps[0].warp == 1.0);
  // B's harmonics are 1.15 times A's, but the corpus's fixed low-pass and noise floor are not scaled: the warp
  // finds most of the ratio (1.09 here), not all of it (a voice resampled as a whole: test_av_model.cpp).
  CHECK(warps[1].warp > 1.05);
  CHECK(warps[1].warp < 1.2);
  CHECK(warps[1].log_likelihood_warped > warps[1].log_likelihood_unwarped);
  const Dataset warped = warped_dataset(corpus, selection, data, warps, "test");
  CHECK(warped.ids() == train.ids());
  for (std::size_t i = 0; i < warped.utterances.size(); ++i) {
    const auto& u = warped.utterances[i];
    const double warp = u.speaker == "A" ? warps[0].warp : warps[1].warp;
    FrontEnd f;
    f.audio.warp = warp;
    const io::Audio audio = io::read_audio(selection[i].audio);
    CHECK(u.audio.mfcc == extract_audio_features(f, audio, u.id).mfcc);
  }
  // One speaker has nothing to pool.
  const std::vector<Utterance> only_a = corpus.select("train", {"A"});
  const Dataset a = load_dataset(corpus, only_a, data, "test");
  CHECK_THROWS_WITH(training_warps(corpus, only_a, a, data, options, {true, 0.8, 1.2, 0.02}), Catch::Contains("pools several; the training set has 1 (A)"));
}
