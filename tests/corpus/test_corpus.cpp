// The STEM-E2VA description and split, manifests, length checks, and the
// frame-synchronous audio/visual streams.
#include "avmap/features/audio_features.hpp"
#include "avmap/features/transforms.hpp"
#include "avmap/features/visual.hpp"
#include "avmap/pipeline/corpus.hpp"
#include "avmap/pipeline/feature_cache.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

using namespace avmap;

namespace {
const std::filesystem::path kData = AVMAP_DATA_DIR;
}

TEST_CASE("STEM-E2VA: the data README's split per speaker", "[io][corpus][stem]") {
  const pipeline::Corpus c = pipeline::stem_e2va(kData / "stem-e2va");
  CHECK(c.utterances.size() == 223);
  // CXYF lacks IA05 (a training utterance).
  CHECK(c.select("train", "CXYF").size() == 71);
  CHECK(c.select("train", "DPM").size() == 72);
  for (const char* s : {"CXYF", "DPM"}) {
    CHECK(c.select("validation", s).size() == 12);
    CHECK(c.select("test", s).size() == 28);
  }
  for (const auto& u : c.select("validation")) CHECK(u.take == "NE");
  for (const auto& u : c.select("test")) CHECK(std::stoi(u.text) >= 13);
  // The manifest round-trips.
  const auto path = test::temp_dir("manifest") / "stem.json";
  pipeline::save_manifest(path, c);
  const pipeline::Corpus back = pipeline::load_manifest(path);
  REQUIRE(back.utterances.size() == c.utterances.size());
  CHECK(back.utterances[5].split == c.utterances[5].split);
  CHECK(back.utterances[5].motion == c.utterances[5].motion);
}

TEST_CASE("a length mismatch beyond the tolerance names both files and durations", "[io][corpus][mocha]") {
  const auto dir = test::temp_dir("manifest_mocha");
  const auto fixture = kData / "fixtures/mocha-timit";
  io::write_file_atomically(dir / "mocha.json", fmt::format(R"({{"name": "mocha", "motion_format": "mocha", "utterances": [
    {{"id": "fsew0_001", "audio": "{}", "motion": "{}", "speaker": "fsew0", "split": "train"}}]}})",
                                                             (fixture / "fsew0_001.wav").string(), (fixture / "fsew0_001.ema").string()));
  const pipeline::Corpus c = pipeline::load_manifest(dir / "mocha.json");
  CHECK_THROWS_WITH(pipeline::load_utterance(c, c.utterances[0], 16000.0),
                    Catch::Contains("fsew0_001: audio") && Catch::Contains("lasts 2.218 s but motion") &&
                        Catch::Contains("lasts 1.932 s"));
  // Within a wide enough tolerance both streams are cut to the shorter one.
  const pipeline::LoadedUtterance u = pipeline::load_utterance(c, c.utterances[0], 16000.0, 0.5);
  CHECK(u.audio.seconds() == Approx(1.932).margin(1e-3));
  CHECK(u.motion.seconds() == Approx(1.932).margin(1e-3));
  io::write_file_atomically(dir / "bad.json", R"({"motion_format": "bvh", "utterances": []})");
  CHECK_THROWS_WITH(pipeline::load_manifest(dir / "bad.json"), Catch::Contains("unknown motion_format 'bvh'"));
  io::write_file_atomically(dir / "broken.json", R"({"motion_format": )");
  CHECK_THROWS_WITH(pipeline::load_manifest(dir / "broken.json"), Catch::Contains("broken.json: invalid manifest"));
}

TEST_CASE("STEM-E2VA utterance: frame-synchronous audio features, visual PCA and MH/MW", "[io][corpus][stem]") {
  const pipeline::Corpus c = pipeline::stem_e2va(kData / "stem-e2va");
  const auto train = c.select("train", "CXYF");
  std::vector<RowMatrix> visual;
  for (std::size_t i = 0; i < 3; ++i) {
    const pipeline::LoadedUtterance u = pipeline::load_utterance(c, train[i], 16000.0);
    const Eigen::Index frames = features::frame_count(u.audio.samples.size(), u.audio.sample_rate, 60.0);
    const io::Motion m = io::resample_motion(u.motion, 60.0, frames);
    const pipeline::VisualLayout layout = pipeline::visual_layout("stem-e2va");
    visual.push_back(pipeline::select_channels(m, layout.channels, train[i].id));
    CHECK(visual.back().cols() == 12);
    const features::AudioFeatures f = features::compute_audio_features(u.audio.samples, u.audio.sample_rate, frames);
    CHECK(features::feature_matrix(f, features::FeatureSet::comb, true).rows() == frames);
    std::vector<features::ArticulatorDefinition> defs;
    for (const auto& a : layout.articulators) defs.push_back({a.name, m.channel(a.plus, "t"), m.channel(a.minus, "t")});
    const RowMatrix art = features::articulators(m.samples, defs);
    CHECK(art.col(0).mean() > 20.0);  // MH: lips ~36 mm apart vertically (sensor to sensor)
    CHECK(art.col(0).mean() < 60.0);
    CHECK(art.col(1).mean() > 40.0);  // MW: corners ~60 mm apart
  }
  const features::PrincipalComponents pca = features::PrincipalComponents::fit(visual, 4);
  CHECK(pca.explained > 0.8);
  const RowMatrix back = pca.back_project(pca.project(visual[0]));
  CHECK((back - visual[0]).cwiseAbs().mean() < 1.0);  // mm
}

TEST_CASE("the feature cache returns what was stored, keyed by content and settings", "[io][corpus][cache]") {
  const auto dir = test::temp_dir("cache");
  std::filesystem::remove_all(dir / "entries");
  const pipeline::FeatureCache cache(dir / "entries");
  io::write_file_atomically(dir / "a.txt", "first");
  const std::string k1 = pipeline::FeatureCache::key({dir / "a.txt"}, "lpc order 12");
  CHECK(pipeline::FeatureCache::key({dir / "a.txt"}, "lpc order 12") == k1);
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
  io::write_file_atomically(dir / "entries" / (k1 + ".npz"), "garbage");
  CHECK_FALSE(cache.load(k1).has_value());  // damaged: a miss
}
