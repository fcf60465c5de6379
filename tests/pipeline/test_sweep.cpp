#include "avmap/pipeline/sweep.hpp"

#include "avmap/io/csv.hpp"
#include "avmap/io/files.hpp"
#include "test_support.hpp"
#include "tiny_corpus.hpp"

#include <catch2/catch.hpp>
#include <set>

#include <cmath>
#include <filesystem>
#include <limits>
#include <map>

using namespace avmap;
using namespace avmap::pipeline;

namespace {

SweepGrid small_grid() {
  SweepGrid g;
  g.speakers = {"CXYF"};
  g.methods = {hmm::MappingMethod::lms, hmm::MappingMethod::hmmi};
  g.features = {"lda", "lpc"};
  g.contexts = {true, false};
  g.states = {5, 12};
  g.mixtures = {1};
  g.covariances = {CovarianceSpec{}};
  g.seeds = {0};
  return g;
}

}  // namespace

TEST_CASE("a sweep grid expands to every combination once", "[io][sweep]") {
  SweepGrid g = small_grid();
  auto configs = g.expand();
  CHECK(configs.size() == 2 * 2 * 2 * 2);
  CHECK(configs.front().key() == "CXYF,lms,lda,1,5,1,full,0");
  g.states = {5, 12, 5};  // repeated values do not repeat configurations
  CHECK(g.expand().size() == configs.size());
  g.states = {0, 5};
  CHECK_THROWS_WITH(g.expand(), Catch::Contains("N must be at least 1"));
  g = small_grid();
  g.features = {"plp"};
  CHECK_THROWS_WITH(g.expand(), Catch::Contains("unknown feature set 'plp'"));
  g = small_grid();
  g.speakers = {"a,b"};
  CHECK_THROWS_WITH(g.expand(), Catch::Contains("cannot be a CSV field"));
  g = small_grid();
  g.methods.clear();
  CHECK_THROWS_WITH(g.expand(), Catch::Contains("no methods"));
}

TEST_CASE("sweep rows read back by configuration — other columns are refused", "[io][sweep]") {
  const auto path = test::temp_dir("sweep") / "sweep.csv";
  std::filesystem::remove(path);
  const std::string header = sweep_header({"validation", "test"}, {"MH", "MW"});
  CHECK(read_sweep_file(path, header).empty());  // no file yet: nothing done

  SweepRow row;
  row.config = small_grid().expand()[3];
  row.iterations = 17;
  row.converged = true;
  row.splits = {{{0.5, 0.25}, {0.8, 1.2}, {0.45, 0.2}}, {{0.4, 0.3}, {0.9, 1.1}, {0.35, 0.25}}};
  const std::string line = format_sweep_row(row);
  CHECK(std::count(line.begin(), line.end(), ',') == std::count(header.begin(), header.end(), ','));
  CHECK(line.rfind(row.config.key() + ",17,1,", 0) == 0);
  CHECK(line.find(",0.375000,0.500000,0.800000,0.450000,") != std::string::npos);  // mean CC, then MH's CC, NMSE, sentence CC

  io::write_file_atomically(path, header + "\n" + line + "\n");
  const auto rows = read_sweep_file(path, header);
  REQUIRE(rows.size() == 1);
  CHECK(rows.begin()->first == row.config.key());
  CHECK(rows.begin()->second == line);

  CHECK_THROWS_WITH(read_sweep_file(path, sweep_header({"validation"}, {"MH", "MW"})),
                    Catch::Contains("sweep.csv: this sweep file has other columns"));
  io::write_file_atomically(path, header + "\n" + line + "\nCXYF,lms,lda,1,5\n");
  CHECK_THROWS_WITH(read_sweep_file(path, header), Catch::Contains("sweep.csv:3: row has 5 columns"));
}

TEST_CASE("a row read back from its exact form is the row, NaN and infinity included", "[pipeline][sweep]") {
  const std::string header = sweep_header({"validation", "test"}, {"MH", "MW"});
  SweepRow row;
  row.config = SweepConfig{"CXYF:speaker>DPM@validation", hmm::MappingMethod::hmmi_mlpg, "comb", false, 24, 3,
                           parse_covariance_spec("full+shrink:0.001:100", "test"), 18446744073709551615ull};
  row.iterations = 41;
  row.converged = false;
  row.log_likelihood = -2.0 / 3.0;
  row.train_seconds = 1e-9 + 1.0 / 7.0;
  row.synth_seconds = 12345.678901234567;
  row.hmmi_iterations = 0.1;
  row.decreases = 2;
  row.hmmi_cap_hits = 3;
  row.hmmi_decreases = 4;
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  row.splits = {{{0.1, nan}, {1.0 / 3.0, inf}, {nan, -0.25}}, {{std::nextafter(0.5, 1.0), 0.3}, {0.9, 1.1}, {0.35, 0.25}}};
  const std::string exact = format_sweep_row(row, true);
  const SweepRow back = parse_sweep_row(exact, header, "row");
  CHECK(back.config.key() == row.config.key());
  CHECK(back.iterations == 41);
  CHECK_FALSE(back.converged);
  CHECK(back.log_likelihood == row.log_likelihood);
  CHECK(back.train_seconds == row.train_seconds);
  CHECK(back.synth_seconds == row.synth_seconds);
  CHECK(back.hmmi_iterations == row.hmmi_iterations);
  CHECK((back.decreases == 2 && back.hmmi_cap_hits == 3 && back.hmmi_decreases == 4));
  REQUIRE(back.splits.size() == 2);
  CHECK(std::isnan(back.splits[0].cc[1]));
  CHECK(std::isnan(back.splits[0].cc_sentence[0]));
  CHECK(back.splits[0].nmse[1] == inf);
  CHECK(back.splits[1].cc[0] == std::nextafter(0.5, 1.0));
  // The file's line of the row read back is the line of the row itself (what rank 0 writes of a rank's row).
  CHECK(format_sweep_row(back) == format_sweep_row(row));
  CHECK(format_sweep_row(back, true) == exact);
  // Not rows: a failed configuration's, one of another width, an unreadable number.
  CHECK_THROWS_WITH(parse_sweep_row(format_failed_sweep_row(row.config, "boom", header), header, "row"), Catch::Contains("failed (boom)"));
  CHECK_THROWS_WITH(parse_sweep_row(exact.substr(0, exact.rfind(',', exact.size() - 2)) + ",", header, "row"),
                    Catch::Contains("row: row has"));
  std::string bad = exact;
  bad.replace(bad.find(",41,"), 4, ",4x,");
  CHECK_THROWS_WITH(parse_sweep_row(bad, header, "row"), Catch::Contains("iterations '4x' is not a whole number"));
}

TEST_CASE("a sweep file from before the event columns is read with those fields empty", "[pipeline][sweep]") {
  const auto path = test::temp_dir("sweep") / "old.csv";
  const std::string header = sweep_header({"test"}, {"MH"});
  std::string old_header = header.substr(0, header.size() - std::string(",error").size());
  old_header.erase(old_header.find(",decreases,hmmi_cap_hits,hmmi_decreases"), 39);
  const std::string old_row = "CXYF,lms,lda,1,5,1,full,0,17,1,-12.5,1.0,0.5,0.000,0.4,0.4,0.9,0.35";
  io::write_file_atomically(path, old_header + "\n" + old_row + "\n");
  bool upgraded = false;
  const auto rows = read_sweep_file(path, header, &upgraded);
  CHECK(upgraded);
  REQUIRE(rows.size() == 1);
  CHECK(rows.begin()->second == "CXYF,lms,lda,1,5,1,full,0,17,1,-12.5,1.0,0.5,0.000,,,,0.4,0.4,0.9,0.35,");
  CHECK_FALSE(sweep_row_failed(rows.begin()->second));
  CHECK(std::count(rows.begin()->second.begin(), rows.begin()->second.end(), ',') == std::count(header.begin(), header.end(), ','));
  io::write_file_atomically(path, header + "\n" + rows.begin()->second + "\n");
  CHECK(read_sweep_file(path, header, &upgraded).size() == 1);
  CHECK_FALSE(upgraded);
}

TEST_CASE("a failed configuration's row: empty results and the error, retried by a rerun", "[pipeline][sweep]") {
  const auto path = test::temp_dir("sweep") / "failed.csv";
  const std::string header = sweep_header({"test"}, {"MH"});
  REQUIRE(header.substr(header.size() - 6) == ",error");
  const SweepConfig config = small_grid().expand()[0];
  const std::string line = format_failed_sweep_row(config, "train: N = 9 states, too \"many\"\nfor 8 frames", header);
  // The message on one line, one RFC 4180 field (quoted, its quotes doubled).
  CHECK(line == config.key() + std::string(std::size_t(std::count(header.begin(), header.end(), ',') - 7), ',') +
                    "\"train: N = 9 states, too \"\"many\"\" for 8 frames\"");
  CHECK(io::split_csv_line(line, "row").back() == "train: N = 9 states, too \"many\" for 8 frames");
  CHECK(io::split_csv_line(line, "row").size() == std::size_t(std::count(header.begin(), header.end(), ',') + 1));
  CHECK(sweep_row_failed(line));
  // A file written before the error column (with the event columns) gains an empty one.
  const std::string before = header.substr(0, header.size() - 6);
  SweepRow row;
  row.config = config;
  row.splits = {{{0.5}, {0.8}, {0.45}}};
  std::string ok = format_sweep_row(row);
  CHECK_FALSE(sweep_row_failed(ok));
  io::write_file_atomically(path, before + "\n" + ok.substr(0, ok.size() - 1) + "\n");
  bool upgraded = false;
  const auto rows = read_sweep_file(path, header, &upgraded);
  CHECK(upgraded);
  REQUIRE(rows.size() == 1);
  CHECK(rows.begin()->second == ok);
  io::write_file_atomically(path, header + "\n" + line + "\n");
  const auto again = read_sweep_file(path, header, &upgraded);
  CHECK_FALSE(upgraded);
  REQUIRE(again.size() == 1);
  CHECK(sweep_row_failed(again.begin()->second));
}

TEST_CASE("R-HMM's visual HMM is trained once for the feature sets and contexts it serves, with the rows it would have alone", "[pipeline][sweep]") {
  const Corpus corpus = load_manifest(test::make_tiny_corpus(test::temp_dir("sweep_visual") / "corpus", 8));
  SweepGrid g;
  g.speakers = {"A+B"};
  g.methods = {hmm::MappingMethod::rhmm};
  g.features = {"lpc", "mfcc"};
  g.contexts = {true, false};
  g.states = {3};
  g.mixtures = {1};
  g.covariances = {CovarianceSpec{}};
  g.seeds = {0, 1};
  SweepOptions o;
  o.eval_splits = {"test"};
  o.model.pca_components = 2;
  o.model.mapper.training.max_iterations = 8;
  o.threads = 2;
  const auto run = [&](const std::vector<SweepConfig>& configs, int* trained) {
    std::map<std::string, SweepRow> rows;
    SweepCallbacks c;
    c.on_row = [&](const SweepRow& row, const SweepProgress& p) {
      rows[row.config.key()] = row;
      *trained = p.visual_models_trained;
    };
    c.on_error = [](const SweepConfig& config, const std::string& error, const SweepProgress&) { FAIL(config.key() << ": " << error); };
    run_sweep(corpus, configs, {}, o, c);
    return rows;
  };
  int trained = 0;
  const auto all = run(g.expand(), &trained);
  REQUIRE(all.size() == 8);
  CHECK(trained == 2);  // one per seed, not one per (features, context, seed)
  // Each configuration alone trains its own and gets the same row.
  for (const auto& config : g.expand()) {
    int alone_trained = 0;
    const auto alone = run({config}, &alone_trained);
    CHECK(alone_trained == 1);
    const SweepRow& shared = all.at(config.key());
    const SweepRow& own = alone.at(config.key());
    CHECK(shared.iterations == own.iterations);
    CHECK(shared.log_likelihood == own.log_likelihood);
    REQUIRE(shared.splits.size() == own.splits.size());
    CHECK(shared.splits[0].cc == own.splits[0].cc);
    CHECK(shared.splits[0].nmse == own.splits[0].nmse);
  }
}

TEST_CASE("a covariance column names its regularisation, the default as before", "[pipeline][sweep]") {
  CHECK(parse_covariance_spec("full", "sweep") == CovarianceSpec{});
  CHECK(CovarianceSpec{}.to_string() == "full");
  const CovarianceSpec eigen = parse_covariance_spec("full+eigen:0.01", "sweep");
  CHECK(eigen.type == hmm::CovarianceType::full);
  CHECK(eigen.regularization.method == kernels::RegularizationMethod::eigen);
  CHECK(eigen.regularization.relative_floor == 0.01);
  CHECK(eigen.to_string() == "full+eigen:0.01");
  CHECK(parse_covariance_spec("diag+shrink:0.001:100", "sweep").to_string() == "diag+shrink:0.001:100");
  SweepGrid g;
  g.speakers = {"CXYF"};
  g.methods = {hmm::MappingMethod::lms};
  g.features = {"lda"};
  g.contexts = {true};
  g.states = {5};
  g.mixtures = {1};
  g.covariances = {CovarianceSpec{}, eigen};
  g.seeds = {0};
  const auto configs = g.expand();
  REQUIRE(configs.size() == 2);
  CHECK(configs[0].key() == "CXYF,lms,lda,1,5,1,full,0");
  CHECK(configs[1].key() == "CXYF,lms,lda,1,5,1,full+eigen:0.01,0");
  CHECK_THROWS_WITH(parse_covariance_spec("full+ridge", "sweep"), Catch::Contains("unknown covariance regularisation"));
}

TEST_CASE("a speaker field's adaptation: parsed, written back, expanded as an axis, refused where it cannot be", "[pipeline][sweep]") {
  const SpeakerField f = parse_speaker_field("A:speaker>B@validation~vtln+cmllr", "test");
  CHECK(f.train == "A");
  CHECK(f.eval == "B");
  CHECK(f.target_split == "validation");
  CHECK(f.adaptation == "vtln+cmllr");
  CHECK(f.to_string() == "A:speaker>B@validation~vtln+cmllr");
  CHECK(f.trained().to_string() == "A:speaker");
  CHECK(parse_speaker_field("A~mllr+var", "test").to_string() == "A~mllr+var");
  CHECK_THROWS_WITH(parse_speaker_field("A>B~sat", "test"), Catch::Contains("unknown adaptation method 'sat'"));
  CHECK_THROWS_WITH(parse_speaker_field("A>B+C~cmllr", "test"), Catch::Contains("an adaptation is to one evaluated speaker, not 'B+C'"));
  CHECK_THROWS_WITH(parse_speaker_field("A>B~", "test"), Catch::Contains("empty part"));
  SweepGrid g = small_grid();
  g.speakers = {"A"};
  g.eval_speakers = {"B"};
  g.adaptations = {"none", "cmllr", "vtln"};
  std::set<std::string> fields;
  for (const auto& c : g.expand()) fields.insert(c.speaker);
  CHECK(fields == std::set<std::string>{"A>B", "A>B~cmllr", "A>B~vtln"});
}
