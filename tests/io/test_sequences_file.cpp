#include "avmap/io/sequences_file.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

using namespace avmap;

TEST_CASE("text sequences: header, comments, blank-line boundaries, lengths files", "[io][sequences]") {
  const auto dir = test::temp_dir("sequences_text");
  const auto csv = dir / "frames.csv";
  io::write_file_atomically(csv, "a,b\n1,2\n3,4 # comment\n\n5,6\n# only a comment\n7, 8\n9;10\n");
  const auto set = io::load_sequences(csv);
  REQUIRE(set.size() == 2);
  CHECK(set.length(0) == 2);
  CHECK(set.length(1) == 3);
  CHECK(set.frames()(4, 1) == 10.0);
  const auto lengths = dir / "lengths.txt";
  io::write_file_atomically(lengths, "1\n4\n");
  const auto relabelled = io::load_sequences(csv, lengths);
  CHECK(relabelled.lengths() == std::vector<Eigen::Index>{1, 4});
}

TEST_CASE("bad sequence files get errors naming the file and the place", "[io][sequences]") {
  const auto dir = test::temp_dir("sequences_bad");
  const auto ragged = dir / "ragged.csv";
  io::write_file_atomically(ragged, "1,2\n3,4,5\n");
  CHECK_THROWS_WITH(io::load_sequences(ragged), Catch::Contains("ragged.csv: line 2: 3 values, expected 2"));
  const auto words = dir / "words.csv";
  io::write_file_atomically(words, "1,2\n3,x\n");
  CHECK_THROWS_WITH(io::load_sequences(words), Catch::Contains("words.csv: line 2: not a list of numbers"));
  const auto nan = dir / "nan.csv";
  io::write_file_atomically(nan, "1,2\n3,nan\n");
  CHECK_THROWS_WITH(io::load_sequences(nan), Catch::Contains("nan.csv: sequence 0, frame 1, dimension 1 is nan"));
  const auto empty = dir / "empty.csv";
  io::write_file_atomically(empty, "");
  CHECK_THROWS_WITH(io::load_sequences(empty), Catch::Contains("empty.csv: no frames"));
  const auto lengths = dir / "bad_lengths.txt";
  io::write_file_atomically(lengths, "1\n");
  CHECK_THROWS_WITH(io::load_sequences(nan, lengths), Catch::Contains("lengths sum to 1 frames but the data has 2"));
  CHECK_THROWS_WITH(io::load_sequences(dir / "absent.csv"), Catch::Contains("absent.csv: no such file"));
}

TEST_CASE(".npz sequence files round-trip", "[io][sequences]") {
  std::mt19937_64 rng(41);
  const auto model = test::random_model(2, 1, 3, hmm::CovarianceType::full, rng);
  const auto set = test::sample_set(model, 4, 9, rng);
  const auto path = test::temp_dir("sequences_npz") / "set.npz";
  io::save_sequences(path, set);
  const auto back = io::load_sequences(path);
  CHECK(back.frames() == set.frames());
  CHECK(back.lengths() == set.lengths());
}
