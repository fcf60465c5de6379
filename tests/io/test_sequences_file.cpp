#include "avmap/io/sequences_file.hpp"

#include "avmap/io/files.hpp"
#include "avmap/io/npy.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>
#include <fmt/format.h>

#include <optional>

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

TEST_CASE("a sequences file read a part at a time: the parts are the whole's, from .npy, stored .npz and text alike", "[io][sequences][shard]") {
  std::mt19937_64 rng(43);
  const auto model = test::random_model(2, 1, 3, hmm::CovarianceType::full, rng);
  const auto set = test::sample_set(model, 7, 11, rng);  // 7 sequences of 11 frames
  const auto dir = test::temp_dir("sequences_parts");
  io::save_sequences(dir / "set.npz", set);
  std::vector<float> single(std::size_t(set.frames().size()));
  for (std::size_t i = 0; i < single.size(); ++i) single[i] = float(set.frames().data()[i]);
  std::string npy = io::format_npy(set.frames().data(), {set.total_frames(), set.dim()});
  io::write_npy(dir / "set.npy", npy);
  // The same frames as float32 (converted a chunk at a time) and as text.
  std::string f4 = npy.substr(0, npy.find('\n') + 1);
  f4.replace(f4.find("<f8"), 3, "<f4");
  f4.append(reinterpret_cast<const char*>(single.data()), single.size() * sizeof(float));
  io::write_npy(dir / "single.npy", f4);
  std::string text;
  for (Eigen::Index t = 0; t < set.total_frames(); ++t) text += fmt::format("{:.17g},{:.17g},{:.17g}\n", set.frames()(t, 0), set.frames()(t, 1), set.frames()(t, 2));
  io::write_file_atomically(dir / "set.csv", text);
  std::vector<std::int64_t> lengths(set.lengths().begin(), set.lengths().end());
  io::write_npy(dir / "lengths.npy", io::format_npy(lengths.data(), {std::int64_t(lengths.size())}));
  struct Case { std::filesystem::path data; std::optional<std::filesystem::path> lengths; bool by_rows; bool exact; };
  for (const Case& c : {Case{dir / "set.npz", std::nullopt, true, true}, Case{dir / "set.npy", dir / "lengths.npy", true, true},
                        Case{dir / "single.npy", dir / "lengths.npy", true, false}, Case{dir / "set.csv", dir / "lengths.npy", false, true}}) {
    INFO(c.data);
    const io::SequencesFile file(c.data, c.lengths);
    CHECK(file.reads_rows() == c.by_rows);
    CHECK(file.lengths() == set.lengths());
    CHECK(file.dim() == 3);
    CHECK(file.total_frames() == 77);
    const hmm::SequenceSet part = file.read(2, 5);
    REQUIRE(part.size() == 3);
    const RowMatrix expected = set.frames().middleRows(22, 33);
    if (c.exact) CHECK(part.frames() == expected);
    else CHECK(part.frames().isApprox(expected.cast<float>().cast<double>(), 0.0));
    const hmm::SequenceShard shard = file.shard(5, 7);
    CHECK(shard.first == 5);
    CHECK(shard.lengths == set.lengths());
    CHECK(shard.held.total_frames() == 22);
    CHECK(file.shard(3, 3).held.size() == 0);
    CHECK_THROWS_WITH(file.read(5, 8), Catch::Contains("sequences [5, 8) of 7"));
  }
  // The lengths must account for every row, checked from the header alone.
  io::write_npy(dir / "short.npy", io::format_npy(lengths.data(), {6}));
  CHECK_THROWS_WITH(io::SequencesFile(dir / "set.npy", dir / "short.npy"), Catch::Contains("set.npy: sequence lengths sum to 66 frames but the data has 77"));
  // A stored member's CRC is checked when all of it is read: a flipped byte in X's last row is found by a whole
  // read, not by a read of the first rows (which do not hold it), and a part is still checked finite.
  std::string bytes = io::read_file(dir / "set.npz");
  const std::size_t x = bytes.find(npy.substr(0, 64));
  REQUIRE(x != std::string::npos);
  bytes[x + npy.size() - 3] = char(bytes[x + npy.size() - 3] ^ 0x10);
  io::write_file_atomically(dir / "flipped.npz", bytes);
  const io::SequencesFile flipped(dir / "flipped.npz");
  REQUIRE(flipped.reads_rows());
  CHECK(flipped.read(0, 3).frames() == set.frames().topRows(33));
  CHECK_THROWS_WITH(flipped.read(0, 7), Catch::Contains("flipped.npz [X]: the member is corrupt: its CRC does not match its bytes"));
  CHECK_THROWS_WITH(io::load_sequences(dir / "flipped.npz"), Catch::Contains("the member is corrupt"));
}
