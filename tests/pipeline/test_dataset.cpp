// Datasets on a generated corpus: damaged feature-cache entries (D7) are
// misses with one warning naming the entry, never training data.
#include "avmap/pipeline/dataset.hpp"

#include "avmap/io/npy.hpp"
#include "avmap/pipeline/feature_cache.hpp"
#include "test_support.hpp"
#include "tiny_corpus.hpp"

#include <catch2/catch.hpp>

using namespace avmap;
using namespace avmap::pipeline;

TEST_CASE("D7: a cache entry with a valid CRC but an unparsable dtype, a 1-row member or wrong columns is a miss", "[pipeline][cache]") {
  const auto dir = test::temp_dir("cache_d7");
  std::filesystem::remove_all(dir / "cache");
  const Corpus corpus = load_manifest(test::make_tiny_corpus(dir / "corpus", 3));
  DatasetOptions o;
  o.cache = dir / "cache";
  const std::vector<Utterance> one = {corpus.utterances[0]};
  const Dataset fresh = load_dataset(corpus, one, o, "test");
  REQUIRE(fresh.from_cache == 0);
  std::vector<std::filesystem::path> entries;
  for (const auto& e : std::filesystem::directory_iterator(o.cache)) entries.push_back(e.path());
  REQUIRE(entries.size() == 1);
  const auto entry = entries[0];
  const auto good = io::read_npz(entry);
  auto rewrite = [&](const std::string& name, const std::string& image) {
    std::vector<std::pair<std::string, std::string>> members;
    for (const auto& [member, array] : good) {
      const std::vector<double> v = array.to_doubles("t");
      members.emplace_back(member, member == name ? image : io::format_npy(v.data(), array.shape));
    }
    io::write_npz(entry, members);  // a sound archive: every CRC is right
  };
  const auto& lpc = good.at("lpc");
  std::string bad_dtype = io::format_npy(lpc.to_doubles("t").data(), lpc.shape);
  bad_dtype.replace(bad_dtype.find("<f8"), 3, "<fX");
  const std::vector<double> row(std::size_t(lpc.shape[1]), 0.0);
  const std::vector<double> wide(std::size_t(lpc.shape[0] * (lpc.shape[1] + 1)), 0.0);
  const std::pair<std::string, std::string> cases[] = {
      {"unsupported dtype '<fX'", bad_dtype},
      {"member 'lpc' is 1×12", io::format_npy(row.data(), {1, lpc.shape[1]})},
      {"member 'lpc' is", io::format_npy(wide.data(), {lpc.shape[0], lpc.shape[1] + 1})},
  };
  for (const auto& [problem, image] : cases) {
    INFO(problem);
    rewrite("lpc", image);
    const Dataset d = load_dataset(corpus, one, o, "test");
    CHECK(d.from_cache == 0);
    REQUIRE(d.warnings.size() == 1);
    CHECK_THAT(d.warnings[0], Catch::Contains(entry.string()) && Catch::Contains(problem) && Catch::Contains("recomputed"));
    REQUIRE(d.utterances.size() == 1);
    CHECK(d.utterances[0].audio.lpc == fresh.utterances[0].audio.lpc);  // recomputed, not the damaged rows
    CHECK(load_dataset(corpus, one, o, "test").from_cache == 1);       // and stored again
  }
  // Every member one row: consistent with each other, not with the durations.
  std::vector<std::pair<std::string, std::string>> members;
  for (const auto& [member, array] : good) {
    const std::vector<double> v = array.to_doubles("t");
    members.emplace_back(member, member == "durations" ? io::format_npy(v.data(), array.shape)
                                                       : io::format_npy(v.data(), {1, array.shape[1]}));
  }
  io::write_npz(entry, members);
  const Dataset d = load_dataset(corpus, one, o, "test");
  REQUIRE(d.warnings.size() == 1);
  CHECK_THAT(d.warnings[0], Catch::Contains("1 frames, but its durations make"));
  CHECK(d.utterances[0].visual.rows() == fresh.utterances[0].visual.rows());
}
