// Speaker normalisation (SPEC §1.6) on the tiny corpus, whose speaker B has
// its markers in another sensor frame and a quieter voice: a model trained
// on A alone and normalised maps B's audio into B's frame when it knows B's
// statistics (from a recording of B), falls back to A's frame when it does
// not, and says which; the statistics survive the file; pooled training; a
// stream with a known target is offline prediction bit for bit; the sweep's
// speaker fields.
#include "avmap/pipeline/av_model_file.hpp"

#include "avmap/features/metrics.hpp"
#include "avmap/io/npy.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/stream.hpp"
#include "avmap/pipeline/sweep.hpp"
#include "test_support.hpp"
#include "tiny_corpus.hpp"
#include "tiny_model.hpp"

#include <catch2/catch.hpp>
#include <fmt/format.h>
#include <unistd.h>  // getpid: ctest runs the test cases as processes side by side, each with its own folders

using namespace avmap;
using namespace avmap::pipeline;

namespace {

struct Setup {
  Corpus corpus;
  Dataset train_a, train_b, train_all, test_b;
  DatasetOptions data;
};

const Setup& setup() {
  static const Setup s = [] {
    Setup s;
    test::SpeakerDifference b;
    b.visual_scale = 1.5;
    b.visual_offset = 40.0;
    b.audio_gain = 0.3;
    s.corpus = load_manifest(test::make_tiny_corpus(test::temp_dir(fmt::format("speaker_normalization_{}", ::getpid())), 10, 1.5, 5, b));
    s.train_a = load_dataset(s.corpus, s.corpus.select("train", {"A"}), s.data, "test");
    s.train_b = load_dataset(s.corpus, s.corpus.select("train", {"B"}), s.data, "test");
    s.train_all = load_dataset(s.corpus, s.corpus.select("train"), s.data, "test");
    s.test_b = load_dataset(s.corpus, s.corpus.select("test", {"B"}), s.data, "test");
    return s;
  }();
  return s;
}

AvModel train(const Dataset& data, Normalization n, hmm::MappingMethod method = hmm::MappingMethod::lms) {
  AvModelOptions o = test::tiny_model_options("mfcc", method);
  o.normalization = n;
  return train_av_model(data, setup().corpus, setup().data, o);
}

// Mean over the frames of the predicted positions minus the measured ones, over all channels (mm).
double frame_bias(const AvModel& model, const Dataset& data, const TargetStatistics& target) {
  double bias = 0.0;
  Eigen::Index frames = 0;
  for (const auto& u : data.utterances) {
    const AvModel::Prediction p = model.predict(u.audio, nullptr, target);
    bias += (p.positions - u.visual).sum() / double(u.visual.cols());
    frames += u.visual.rows();
  }
  return bias / double(frames);
}

std::vector<const UtteranceStreams*> pointers(const Dataset& d) {
  std::vector<const UtteranceStreams*> out;
  for (const auto& u : d.utterances) out.push_back(&u);
  return out;
}

}  // namespace

TEST_CASE("a speaker-normalised model predicts in the target's sensor frame when it knows the target", "[pipeline][normalization]") {
  const Setup& s = setup();
  const AvModel plain = train(s.train_a, Normalization::none);
  const AvModel normalised = train(s.train_a, Normalization::speaker);
  REQUIRE(normalised.speakers.size() == 1);
  CHECK(normalised.speakers[0].speaker == "A");
  CHECK(normalised.speakers[0].frames == s.train_a.frames());
  // B's frame: ×1.5 and +40 mm. The plain model predicts in A's frame, as does the normalised one
  // with nothing known of B (the training speakers' average); with B's statistics from a recording of
  // B (its training utterances), in B's.
  const TargetStatistics b = normalised.target_statistics(pointers(s.train_b), "B's training split");
  const double bias_plain = frame_bias(plain, s.test_b, {}), bias_unknown = frame_bias(normalised, s.test_b, {}),
               bias_known = frame_bias(normalised, s.test_b, b);
  CAPTURE(bias_plain, bias_unknown, bias_known);
  CHECK(bias_plain < -30.0);
  CHECK(bias_unknown < -30.0);
  CHECK(std::abs(bias_known) < 2.0);
  // Scores: NMSE of the positions falls, and the mouth opening still follows B's audio.
  const AvEvaluation e_plain = evaluate_av_model(plain, s.test_b, false);
  const AvEvaluation e_known = evaluate_av_model(normalised, s.test_b, false, 0, {}, {{"B", b}});
  CHECK(e_known.positions.pooled.nmse.mean() < 0.1 * e_plain.positions.pooled.nmse.mean());
  CHECK(e_known.articulators.pooled.correlation(0) > 0.8);
  // The evaluation's roughness: of the predicted articulators over the measured ones', per articulator.
  REQUIRE(e_known.roughness.size() == 2);
  std::vector<RowMatrix> predicted_mh, measured_mh;
  for (const auto& u : s.test_b.utterances) {
    predicted_mh.push_back(normalised.predict(u.audio, nullptr, b).articulators.col(0));
    measured_mh.push_back(features::articulators(u.visual, articulator_definitions(s.corpus.layout)).col(0));
  }
  CHECK(e_known.roughness(0) == Approx(features::roughness(predicted_mh) / features::roughness(measured_mh)).epsilon(1e-12));
  // Which statistics were used, in words.
  CHECK(normalised.describe(b) == "audio from B's training split; visual from B's training split");
  CHECK(normalised.describe({}) == "audio per utterance; visual from the training speakers' average (1 speaker)");
  CHECK(plain.describe(b).empty());
}

TEST_CASE("evaluation targets: a recording of the speaker, else the model's statistics of a training speaker, else unknown",
          "[pipeline][normalization]") {
  const Setup& s = setup();
  const AvModel m = train(s.train_a, Normalization::speaker);
  const Dataset test_all = load_dataset(s.corpus, s.corpus.select("test"), s.data, "test");
  REQUIRE(test_all.speakers() == std::vector<std::string>{"A", "B"});
  const TargetMap known = evaluation_targets(m, test_all.speakers(), nullptr, "");
  REQUIRE(known.size() == 2);
  CHECK(known.at("A").source == "the model's statistics of A");
  CHECK(known.at("A").visual->mean == m.speakers[0].visual.mean);
  CHECK_FALSE(known.at("B").visual);
  const TargetMap recorded = evaluation_targets(m, test_all.speakers(), &s.train_b, "train split");
  CHECK(recorded.at("B").source == "B's train split (4 utterances)");
  CHECK(recorded.at("A").source == "the model's statistics of A");
  CHECK(evaluation_targets(train(s.train_a, Normalization::none), test_all.speakers(), &s.train_b, "train split").empty());
}

TEST_CASE("pooled normalised training keeps each speaker's statistics, and the file keeps them", "[pipeline][normalization]") {
  const Setup& s = setup();
  for (auto n : {Normalization::speaker, Normalization::utterance}) {
    CAPTURE(to_string(n));
    const AvModel m = train(s.train_all, n, hmm::MappingMethod::lms_mlpg);
    REQUIRE(m.speakers.size() == 2);
    CHECK(m.statistics_of("B")->visual.mean.mean() > m.statistics_of("A")->visual.mean.mean() + 30.0);
    const auto path = test::temp_dir(fmt::format("normalised_bundle_{}", ::getpid())) / fmt::format("{}.npz", to_string(n));
    save_av_model(path, m);
    const AvModel back = load_av_model(path);
    CHECK(back.normalization == n);
    REQUIRE(back.speakers.size() == 2);
    CHECK(back.speakers[1].speaker == m.speakers[1].speaker);
    CHECK(back.speakers[1].frames == m.speakers[1].frames);
    const TargetStatistics b = back.known_target("B");
    for (const auto& u : s.test_b.utterances) {
      CHECK(back.predict(u.audio, nullptr, b).positions == m.predict(u.audio, nullptr, m.known_target("B")).positions);
      CHECK(back.predict(u.audio).positions == m.predict(u.audio).positions);
    }
    // Each speaker's own statistics put it in its own frame.
    CHECK(std::abs(frame_bias(m, s.test_b, b)) < 2.0);
    // Files whose statistics do not fit are refused, naming the file.
    const auto broken = test::temp_dir(fmt::format("normalised_bundle_{}", ::getpid())) / "broken.npz";
    AvModel wrong = m;
    wrong.speakers[1].audio.mean = m.speakers[1].audio.mean.head(3).eval();  // finite values, only the size is wrong
    wrong.speakers[1].audio.scale.setOnes(3);
    save_av_model(broken, wrong);
    CHECK_THROWS_WITH(load_av_model(broken), Catch::Contains("broken.npz") && Catch::Contains("speaker B's statistics are over 3 audio"));
    wrong = m;
    wrong.speakers.clear();
    save_av_model(broken, wrong);
    CHECK_THROWS_WITH(load_av_model(broken), Catch::Contains("broken.npz") && Catch::Contains("with statistics of 0 speakers"));
  }
  CHECK_THROWS_WITH(parse_normalization("cmvn", "train"), Catch::Contains("unknown normalisation 'cmvn'"));
}

TEST_CASE("a stream of a normalised model with a known target is offline prediction, and without one it runs on estimates",
          "[pipeline][normalization]") {
  const Setup& s = setup();
  const AvModel m = train(s.train_all, Normalization::speaker);
  const auto& u = s.test_b.utterances.front();
  const io::Audio audio = load_utterance(s.corpus, s.corpus.select("test", {"B"}).front(), 0.0).audio;
  StreamOptions o;
  o.lag = 100000;
  o.target = m.known_target("B");
  const AvModel::Prediction offline = m.predict(audio, "test", nullptr, o.target);
  CHECK(stream_recording(m, audio, o).positions == offline.positions);
  o.target = {};
  o.lag = 6;
  const AvModel::Prediction running = stream_recording(m, audio, o);
  REQUIRE(running.positions.rows() == u.visual.rows());
  CHECK(running.positions.allFinite());
}

TEST_CASE("sweep speaker fields: training and evaluated selections, normalisation, target split", "[pipeline][normalization][sweep]") {
  const SpeakerField f = parse_speaker_field("A+B:speaker>B@validation", "test");
  CHECK(f.train == "A+B");
  CHECK(f.eval == "B");
  CHECK(f.normalization == Normalization::speaker);
  CHECK(f.target_split == "validation");
  CHECK(f.to_string() == "A+B:speaker>B@validation");
  CHECK(parse_speaker_field("A", "test").to_string() == "A");
  CHECK(parse_speaker_field("A>A", "test").to_string() == "A");
  CHECK(parse_speaker_field("A>B:utterance", "test").to_string() == "A:utterance>B");
  CHECK_THROWS_WITH(parse_speaker_field("A>B@train", "test"), Catch::Contains("only a normalised model"));
  CHECK_THROWS_WITH(parse_speaker_field("A>", "test"), Catch::Contains("empty part"));
  CHECK_THROWS_WITH(parse_speaker_field("A:speaker:utterance", "test"), Catch::Contains("twice"));
  SweepGrid g;
  g.speakers = {"A", "A+B"};
  g.eval_speakers = {"A", "B"};
  g.normalizations = {Normalization::none, Normalization::speaker};
  g.target_split = "train";
  g.methods = {hmm::MappingMethod::lms};
  g.features = {"mfcc"};
  g.contexts = {true};
  g.states = {3};
  g.mixtures = {1};
  g.covariances = {CovarianceSpec{}};
  g.seeds = {0};
  std::vector<std::string> fields;
  for (const auto& c : g.expand()) fields.push_back(c.speaker);
  CHECK(fields == std::vector<std::string>{"A", "A:speaker@train", "A>B", "A:speaker>B@train", "A+B>A", "A+B:speaker>A@train", "A+B>B",
                                           "A+B:speaker>B@train"});
}
