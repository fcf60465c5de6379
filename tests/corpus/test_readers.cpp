// Readers on the real fixtures in the data folder (AVMAP_DATA_DIR).
#include "avmap/io/audio.hpp"
#include "avmap/io/files.hpp"
#include "avmap/io/motion.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include "corpus_data.hpp"

#include <catch2/catch.hpp>

using namespace avmap;

namespace {
using avmap::test::kData;
// Every test here reads the data folder: without it they all report Skipped.
const bool kNeedsData = test::require_folder(kData / "stem-e2va");
}

TEST_CASE("STEM-E2VA: MAT motion at 250 Hz, 42 channels, matching its audio", "[io][corpus][stem]") {
  const io::Motion m = io::read_stem_e2va(kData / "stem-e2va/matfiles/CXYFIA01.mat");
  CHECK(m.rate == 250.0);
  REQUIRE(m.samples.cols() == 42);
  CHECK(m.channels[0] == "UL_x");
  CHECK(m.channels[6 * 3 + 2] == "RC_z");
  CHECK(m.samples.allFinite());
  const io::Audio a = io::read_audio(kData / "stem-e2va/wavfiles/CXYFIA01.wav");
  CHECK(a.sample_rate == 48000.0);
  CHECK(std::abs(a.seconds() - m.seconds()) < 0.02);  // data README: within 20 ms
  // Lip corners are further apart than the lips' vertical opening.
  const auto& s = m.samples;
  const double width = (s.col(m.channel("LC_x", "t")) - s.col(m.channel("RC_x", "t"))).cwiseAbs().mean()
                     + (s.col(m.channel("LC_y", "t")) - s.col(m.channel("RC_y", "t"))).cwiseAbs().mean();
  CHECK(width > 20.0);  // mm
}

TEST_CASE("Haskins MVIEW: struct of 8 sensors at 100 Hz with 44.1 kHz audio", "[io][corpus][mview]") {
  io::Audio audio;
  const io::Motion m = io::read_mview(kData / "fixtures/haskins-mview/F01_B01_S01_R01_N.mat", &audio);
  CHECK(m.rate == 100.0);
  CHECK(m.samples.cols() == 48);
  CHECK(m.channel("JAW_y", "t") >= 0);
  CHECK(m.channel("ML_x", "t") >= 0);
  CHECK(audio.sample_rate == 44100.0);
  CHECK(std::abs(audio.seconds() - m.seconds()) < 0.05);
  CHECK(m.samples.allFinite());
}

TEST_CASE("MOCHA-TIMIT ASCII EMA: 18 channels at 500 Hz in mm — its audio is longer", "[io][corpus][mocha]") {
  const io::Motion m = io::read_mocha_ema(kData / "fixtures/mocha-timit/fsew0_001.ema");
  CHECK(m.rate == 500.0);
  CHECK(m.samples.rows() == 966);
  CHECK(m.samples.cols() == 18);
  CHECK(m.channels.front() == "LI_x");
  CHECK(m.samples(0, 0) == Approx(2.07726181));  // column 4 of the first row / 100
  CHECK(m.seconds() == Approx(1.932));
  const io::Audio a = io::read_audio(kData / "fixtures/mocha-timit/fsew0_001.wav");
  CHECK(a.seconds() == Approx(2.2184).margin(0.001));
}

TEST_CASE("XRMB .txy: 16 pellet channels at 145.6 Hz, missing values interpolated", "[io][corpus][xrmb]") {
  const std::string raw = io::read_file(kData / "fixtures/xrmb/jw11_tp005.txy");
  REQUIRE(raw.find("1000000") != std::string::npos);
  const io::Motion m = io::read_xrmb(kData / "fixtures/xrmb/jw11_tp005.txy");
  CHECK(m.rate == Approx(145.645).epsilon(1e-3));
  CHECK(m.samples.rows() == 730);
  CHECK(m.samples.cols() == 16);
  CHECK(m.samples.allFinite());
  CHECK(m.samples.cwiseAbs().maxCoeff() < 200.0);  // mm: no 1000000 left anywhere
}

TEST_CASE("truncated, empty and wrong-type motion files get clear errors", "[io][corpus]") {
  const auto dir = test::temp_dir("readers_bad");
  const std::string mat = io::read_file(kData / "stem-e2va/matfiles/CXYFIA01.mat");
  io::write_file_atomically(dir / "truncated.mat", mat.substr(0, mat.size() / 3));
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "truncated.mat"), Catch::StartsWith((dir / "truncated.mat").string() + ": "));
  io::write_file_atomically(dir / "empty.mat", "");
  CHECK_THROWS_WITH(io::read_stem_e2va(dir / "empty.mat"), Catch::StartsWith((dir / "empty.mat").string() + ": "));
  CHECK_THROWS_WITH(io::read_stem_e2va(kData / "stem-e2va/wavfiles/CXYFIA01.wav"), Catch::Contains("CXYFIA01.wav: "));
  CHECK_THROWS_WITH(io::read_stem_e2va(kData / "fixtures/haskins-mview/F01_B01_S01_R01_N.mat"), Catch::Contains("F01_B01_S01_R01_N.mat: "));
  io::write_file_atomically(dir / "short.ema", "0.0 1 2 3\n");
  CHECK_THROWS_WITH(io::read_mocha_ema(dir / "short.ema"), Catch::Contains("short.ema: line 1: 4 values, expected 22"));
  io::write_file_atomically(dir / "empty.txy", "");
  CHECK_THROWS_WITH(io::read_xrmb(dir / "empty.txy"), Catch::Contains("empty.txy: no frames"));
  std::string all_missing;
  for (int t = 0; t < 5; ++t) {
    all_missing += std::to_string(t * 6866);
    for (int c = 0; c < 16; ++c) all_missing += "\t1000000";
    all_missing += "\n";
  }
  io::write_file_atomically(dir / "missing.txy", all_missing);
  CHECK_THROWS_WITH(io::read_xrmb(dir / "missing.txy"), Catch::Contains("channel UL_x is missing in 5 of 5 samples"));
}

TEST_CASE("marker CSV and motion resampling", "[io][corpus]") {
  const auto dir = test::temp_dir("markers");
  io::write_file_atomically(dir / "m.csv", "a_x,a_y\n0,0\n1,10\nnan,20\n3,30\n");
  const io::Motion m = io::read_marker_csv(dir / "m.csv", 100.0);
  CHECK(m.samples(2, 0) == Approx(2.0));  // interpolated
  const io::Motion r = io::resample_motion(m, 200.0, 7);
  CHECK(r.samples(1, 1) == Approx(5.0));
  CHECK(r.samples(6, 0) == Approx(3.0));  // clamped past the end
}
