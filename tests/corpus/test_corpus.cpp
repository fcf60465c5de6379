// The STEM-E2VA description and split, manifests, length checks and the
// corpus policy, and the frame-synchronous audio/visual streams, on the real
// corpora of the data folder.
#include "avmap/features/audio_features.hpp"
#include "avmap/features/transforms.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/pipeline/corpus.hpp"
#include "avmap/pipeline/corpus_check.hpp"
#include "avmap/pipeline/dataset.hpp"
#include "avmap/pipeline/feature_cache.hpp"
#include "test_support.hpp"

#include "corpus_data.hpp"

#include <catch2/catch.hpp>

using namespace avmap;

namespace {
using avmap::test::kData;

pipeline::Corpus mocha_corpus(const std::filesystem::path& dir) {
  const auto fixture = kData / "fixtures/mocha-timit";
  io::write_file_atomically(dir / "mocha.json", fmt::format(R"({{"name": "mocha", "motion_format": "mocha", "utterances": [
    {{"id": "fsew0_001", "audio": "{}", "motion": "{}", "speaker": "fsew0"}}]}})",
                                                             (fixture / "fsew0_001.wav").string(), (fixture / "fsew0_001.ema").string()));
  return pipeline::load_manifest(dir / "mocha.json");
}
}  // namespace

TEST_CASE("STEM-E2VA: the data README's split per speaker", "[pipeline][corpus][stem]") {
  const pipeline::Corpus c = pipeline::stem_e2va(kData / "stem-e2va");
  CHECK(c.utterances.size() == 223);
  CHECK(c.notes.empty());
  CHECK(c.speakers() == std::vector<std::string>{"CXYF", "DPM"});
  // CXYF lacks IA05 (a training utterance).
  CHECK(c.select("train", {"CXYF"}).size() == 71);
  CHECK(c.select("train", {"DPM"}).size() == 72);
  CHECK(c.select("train", {"CXYF", "DPM"}).size() == 143);
  for (const char* s : {"CXYF", "DPM"}) {
    CHECK(c.select("validation", {s}).size() == 12);
    CHECK(c.select("test", {s}).size() == 28);
  }
  for (const auto& u : c.select("validation")) CHECK(u.take == "NE");
  for (const auto& u : c.select("test")) CHECK(std::stoi(u.text) >= 13);
  // The manifest round-trips, with paths relative to its folder when they lie under it.
  const auto path = test::temp_dir("manifest") / "stem.json";
  pipeline::save_manifest(path, c);
  const pipeline::Corpus back = pipeline::load_manifest(path);
  REQUIRE(back.utterances.size() == c.utterances.size());
  CHECK(back.utterances[5].split == c.utterances[5].split);
  CHECK(back.utterances[5].speaker == c.utterances[5].speaker);
  CHECK(std::filesystem::equivalent(back.utterances[5].motion, c.utterances[5].motion));
  CHECK(back.layout == c.layout);
}

TEST_CASE("a length mismatch beyond the tolerance names both files and durations", "[pipeline][corpus][mocha]") {
  const auto dir = test::temp_dir("manifest_mocha");
  const pipeline::Corpus c = mocha_corpus(dir);
  CHECK(c.utterances[0].split == "train");  // the default split
  CHECK_THROWS_WITH(pipeline::load_utterance(c, c.utterances[0], 16000.0),
                    Catch::Contains("fsew0_001: audio") && Catch::Contains("lasts 2.218 s but motion") &&
                        Catch::Contains("lasts 1.932 s"));
  // Within a wide enough tolerance both streams are cut to the shorter one.
  const pipeline::LoadedUtterance u = pipeline::load_utterance(c, c.utterances[0], 16000.0, 0.5);
  CHECK(u.audio.seconds() == Approx(1.932).margin(1e-3));
  CHECK(u.motion.seconds() == Approx(1.932).margin(1e-3));
  CHECK(u.audio_seconds == Approx(2.218).margin(1e-3));
}

TEST_CASE("the corpus policy skips unusable utterances and says why, and strict makes them errors", "[pipeline][corpus][policy]") {
  const auto dir = test::temp_dir("policy");
  const auto stem = kData / "stem-e2va";
  // Three STEM-E2VA utterances and the MOCHA-like mismatch made by hand: one's motion is missing.
  io::write_file_atomically(dir / "three.json", fmt::format(R"({{"motion_format": "stem-e2va", "utterances": [
    {{"id": "a", "audio": "{0}/wavfiles/CXYFIA01.wav", "motion": "{0}/matfiles/CXYFIA01.mat"}},
    {{"id": "b", "audio": "{0}/wavfiles/CXYFIA02.wav", "motion": "{0}/matfiles/absent.mat"}},
    {{"id": "c", "audio": "{0}/wavfiles/CXYFIA03.wav", "motion": "{0}/matfiles/CXYFIA01.mat"}}]}})",
                                                            stem.string()));
  const pipeline::Corpus c = pipeline::load_manifest(dir / "three.json");
  CHECK(c.speakers() == std::vector<std::string>{"three"});  // the manifest's name
  pipeline::DatasetOptions o;
  std::size_t calls = 0, last_done = 0, total = 0;
  o.on_progress = [&](const pipeline::LoadProgress& p) { ++calls, last_done = p.done, total = p.total; };  // serialised
  const pipeline::Dataset d = pipeline::load_dataset(c, c.utterances, o, "test");
  CHECK(calls == 3);
  CHECK(last_done == 3);
  CHECK(total == 3);
  REQUIRE(d.utterances.size() == 1);
  CHECK(d.utterances[0].id == "a");
  REQUIRE(d.skipped.size() == 2);
  CHECK(d.skipped[0].id == "b");
  CHECK_THAT(d.skipped[0].reason, Catch::Contains("absent.mat: no such file"));
  CHECK(d.skipped[1].id == "c");
  CHECK_THAT(d.skipped[1].reason, Catch::Contains("but motion") && Catch::Contains("tolerance 0.050 s"));
  o.policy.strict = true;
  CHECK_THROWS_WITH(pipeline::load_dataset(c, c.utterances, o, "test"),
                    Catch::Contains("2 of 3 utterances unusable") && Catch::Contains("b: ") && Catch::Contains("c: audio"));
  o.policy.strict = false;
  CHECK_THROWS_WITH(pipeline::load_dataset(c, {c.utterances[1]}, o, "test"), Catch::Contains("the utterance is not usable"));
  // The scan reports every problem at once.
  const auto checks = pipeline::check_utterances(c, c.utterances, {}, 0.05);
  REQUIRE(checks.size() == 3);
  CHECK(checks[0].usable());
  CHECK_FALSE(checks[1].usable());
  CHECK_FALSE(checks[2].usable());
  CHECK(checks[2].audio_rate == 48000.0);
}

TEST_CASE("manifests: unknown keys, missing fields and csv without a layout are refused", "[pipeline][corpus]") {
  const auto dir = test::temp_dir("manifest_errors");
  auto refused = [&](const std::string& json, const std::string& message) {
    io::write_file_atomically(dir / "m.json", json);
    CHECK_THROWS_WITH(pipeline::load_manifest(dir / "m.json"), Catch::Contains("m.json") && Catch::Contains(message));
  };
  refused(R"({"motion_format": "bvh", "utterances": []})", "unknown motion_format 'bvh' (expected one of stem-e2va");
  refused(R"({"motion_format": )", "invalid manifest");
  refused(R"({"utterances": [{"id": "a", "audio": "a.wav", "motion": "a.ema"}]})", "no \"motion_format\"");
  refused(R"({"motion_format": "mocha", "utterances": [{"id": "a", "audio": "a.wav", "motoin": "a.ema"}]})",
          "utterance 0 has an unknown key 'motoin'");
  refused(R"({"motion_format": "mocha", "utterances": [{"id": "a", "motion": "a.ema"}]})", "utterance 'a' has no \"audio\"");
  refused(R"({"motion_format": "mocha", "utterances": [{"id": "a", "audio": "a.wav", "motion": "a.ema"}, {"id": "a", "audio": "b.wav", "motion": "b.ema"}]})",
          "duplicate utterance id 'a'");
  refused(R"({"motion_format": "csv", "motion_rate": 100, "utterances": [{"id": "a", "audio": "a.wav", "motion": "a.csv"}]})",
          "csv motion needs a \"layout\"");
  refused(R"({"motion_format": "csv", "layout": {"channels": ["y"]}, "utterances": [{"id": "a", "audio": "a.wav", "motion": "a.csv"}]})",
          "positive \"motion_rate\"");
  refused(R"({"motion_format": "mocha", "layout": {"channels": ["UL_y"], "articulators": [{"name": "MH", "plus": "UL_y", "minus": "LL_y"}]},
              "utterances": [{"id": "a", "audio": "a.wav", "motion": "a.ema"}]})",
          "articulator MH uses channel 'LL_y', which is not in the visual vector");
  // mview needs no audio path: the audio is in the MAT file.
  io::write_file_atomically(dir / "m.json", R"({"motion_format": "mview", "utterances": [{"id": "a", "motion": "a.mat"}]})");
  CHECK(pipeline::load_manifest(dir / "m.json").utterances[0].audio.empty());
}

TEST_CASE("MOCHA's CH is measured from channels of its visual vector", "[pipeline][corpus][mocha]") {
  const pipeline::VisualLayout l = pipeline::builtin_layout("mocha");
  const auto defs = pipeline::articulator_definitions(l);
  REQUIRE(defs.size() == 2);
  CHECK(defs[1].name == "CH");
  CHECK(l.channels[std::size_t(defs[1].plus)] == "UI_y");
  CHECK(l.channels[std::size_t(defs[1].minus)] == "LI_y");
  for (const auto& format : pipeline::motion_formats())
    if (format != "csv") CHECK_NOTHROW(pipeline::validate(pipeline::builtin_layout(format), format));
  CHECK_THROWS_WITH(pipeline::builtin_layout("csv"), Catch::Contains("no built-in visual layout"));
  const auto dir = test::temp_dir("mocha_ch");
  pipeline::DatasetOptions o;
  o.policy.length_tolerance = 0.3;
  const pipeline::Corpus c = mocha_corpus(dir);
  const pipeline::Dataset d = pipeline::load_dataset(c, c.utterances, o, "test");
  REQUIRE(d.utterances.size() == 1);
  CHECK(d.utterances[0].visual.cols() == 8);
  CHECK(d.utterances[0].articulators.cols() == 2);
  CHECK(d.utterances[0].articulators.col(1).mean() > 0.0);  // the jaw opens below the upper incisor
}

TEST_CASE("a folder of audio + motion pairs becomes a manifest", "[pipeline][corpus]") {
  pipeline::FolderManifestOptions o;
  o.folder = kData / "fixtures/mocha-timit";
  o.motion_format = "mocha";
  o.speaker_pattern = "^([a-z]+[0-9])_";
  o.split_rules = {{"test", ".*_00[1-3]"}};
  const pipeline::Corpus c = pipeline::folder_corpus(o);
  REQUIRE(c.utterances.size() == 1);
  CHECK(c.utterances[0].id == "fsew0_001");
  CHECK(c.utterances[0].speaker == "fsew0");
  CHECK(c.utterances[0].split == "test");
  CHECK(c.utterances[0].audio.filename() == "fsew0_001.wav");
  CHECK(c.name == "mocha-timit");
  // MVIEW: two MAT files with their audio inside; no audio files needed.
  o = {};
  o.folder = kData / "fixtures/haskins-mview";
  o.motion_format = "mview";
  const pipeline::Corpus m = pipeline::folder_corpus(o);
  CHECK(m.utterances.size() == 2);
  for (const auto& u : m.utterances) CHECK(u.audio.empty());
  o.motion_format = "xrmb";
  CHECK_THROWS_WITH(pipeline::folder_corpus(o), Catch::Contains("no .txy motion files"));
}

TEST_CASE("STEM-E2VA utterance: frame-synchronous audio features, visual PCA and MH/MW", "[pipeline][corpus][stem]") {
  const pipeline::Corpus c = pipeline::stem_e2va(kData / "stem-e2va");
  const auto train = c.select("train", {"CXYF"});
  const pipeline::Dataset d = pipeline::load_dataset(c, {train.begin(), train.begin() + 3}, {}, "test");
  std::vector<RowMatrix> visual;
  for (const auto& u : d.utterances) {
    visual.push_back(u.visual);
    CHECK(u.visual.cols() == 12);
    CHECK(u.speaker == "CXYF");
    CHECK(features::feature_matrix(u.audio, features::FeatureSet::comb, true).rows() == u.visual.rows());
    CHECK(u.articulators.col(0).mean() > 20.0);  // MH: lips ~36 mm apart vertically (sensor to sensor)
    CHECK(u.articulators.col(0).mean() < 60.0);
    CHECK(u.articulators.col(1).mean() > 40.0);  // MW: corners ~60 mm apart
  }
  const features::PrincipalComponents pca = features::PrincipalComponents::fit(visual, 4);
  CHECK(pca.explained > 0.8);
  const RowMatrix back = pca.back_project(pca.project(visual[0]));
  CHECK((back - visual[0]).cwiseAbs().mean() < 1.0);  // mm
}

TEST_CASE("the feature cache returns what was stored, keyed by content and settings", "[pipeline][corpus][cache]") {
  const auto dir = test::temp_dir("cache");
  std::filesystem::remove_all(dir / "entries");
  const pipeline::FeatureCache cache(dir / "entries");
  io::write_file_atomically(dir / "a.txt", "first");
  const std::string k1 = pipeline::FeatureCache::key({dir / "a.txt"}, "lpc order 12");
  CHECK(pipeline::FeatureCache::key({dir / "a.txt"}, "lpc order 12") == k1);
  CHECK(pipeline::FeatureCache::key({dir / "a.txt", ""}, "lpc order 12") == k1);  // empty paths are skipped
  CHECK(pipeline::FeatureCache::key({dir / "a.txt"}, "lpc order 10") != k1);
  CHECK_FALSE(cache.load(k1).has_value());
  RowMatrix m(2, 3);
  m << 1, 2, 3, 4, 5, 6;
  cache.store(k1, {{"lpc", m}});
  const auto back = cache.load(k1);
  REQUIRE(back.has_value());
  CHECK(back->at("lpc") == m);
  io::write_file_atomically(dir / "a.txt", "changed");
  CHECK(pipeline::FeatureCache::key({dir / "a.txt"}, "lpc order 12") != k1);
  io::write_file_atomically(cache.path_of(k1), "garbage");
  std::string problem;
  CHECK_FALSE(cache.load(k1, &problem).has_value());  // damaged: a miss, with what is wrong
  CHECK_THAT(problem, Catch::Contains(cache.path_of(k1).string()));
}

TEST_CASE("the dataset cache: a hit equals the computation, every front-end setting keys it, the policy still applies",
          "[pipeline][corpus][cache]") {
  const auto dir = test::temp_dir("dataset_cache");
  std::filesystem::remove_all(dir / "cache");
  const pipeline::Corpus c = mocha_corpus(dir);
  pipeline::DatasetOptions o;
  o.cache = dir / "cache";
  o.policy.length_tolerance = 0.3;
  const pipeline::Dataset first = pipeline::load_dataset(c, c.utterances, o, "test");
  const pipeline::Dataset again = pipeline::load_dataset(c, c.utterances, o, "test");
  CHECK(first.from_cache == 0);
  CHECK(again.from_cache == 1);
  CHECK(again.utterances[0].audio.mfcc == first.utterances[0].audio.mfcc);
  CHECK(again.utterances[0].visual == first.utterances[0].visual);
  // The tolerance is checked on a hit too (the cached entry keeps both durations).
  o.policy.length_tolerance = 0.05;
  CHECK_THROWS_WITH(pipeline::load_dataset(c, c.utterances, o, "test"), Catch::Contains("the utterance is not usable") && Catch::Contains("lasts 1.932 s"));
  o.policy.length_tolerance = 0.3;
  // Any front-end setting changes the features, so it misses: Hamming window and FFT length among them.
  pipeline::DatasetOptions changed = o;
  changed.front_end.audio.framing.hamming = false;
  CHECK(pipeline::load_dataset(c, c.utterances, changed, "test").from_cache == 0);
  changed = o;
  changed.front_end.audio.mfcc.fft_length = 2048;
  const pipeline::Dataset longer = pipeline::load_dataset(c, c.utterances, changed, "test");
  CHECK(longer.from_cache == 0);
  CHECK(longer.utterances[0].audio.mfcc != first.utterances[0].audio.mfcc);
  // A damaged entry is a miss with one warning naming it.
  for (const auto& entry : std::filesystem::directory_iterator(dir / "cache")) io::write_file_atomically(entry.path(), "garbage");
  const pipeline::Dataset repaired = pipeline::load_dataset(c, c.utterances, o, "test");
  CHECK(repaired.from_cache == 0);
  REQUIRE(repaired.warnings.size() == 1);
  CHECK_THAT(repaired.warnings[0], Catch::Contains("damaged feature-cache entry for fsew0_001") && Catch::Contains("recomputed"));
  CHECK(repaired.utterances[0].audio.mfcc == first.utterances[0].audio.mfcc);
}
