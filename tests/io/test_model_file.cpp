// Model files: exact round trip, clear errors on damage, readable by numpy.
#include "avmap/io/model_file.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <cstdlib>
#include <fstream>

using namespace avmap;
using namespace avmap::hmm;

namespace {
void check_identical(const GmmHmm& a, const GmmHmm& b) {
  CHECK(a.states == b.states);
  CHECK(a.mixtures == b.mixtures);
  CHECK(a.dim == b.dim);
  CHECK(a.covariance == b.covariance);
  CHECK(a.topology == b.topology);
  CHECK(a.log_initial == b.log_initial);
  CHECK(a.log_transition == b.log_transition);
  CHECK(a.log_weights == b.log_weights);
  CHECK(a.means == b.means);
  CHECK(a.variances == b.variances);
  REQUIRE(a.covariances.size() == b.covariances.size());
  for (std::size_t k = 0; k < a.covariances.size(); ++k) CHECK(a.covariances[k] == b.covariances[k]);
}
}  // namespace

TEST_CASE("model files round-trip exactly", "[io][model]") {
  std::mt19937_64 rng(31);
  const auto dir = test::temp_dir("model_roundtrip");
  for (auto type : {CovarianceType::full, CovarianceType::diagonal}) {
    for (auto topology : {Topology::ergodic, Topology::left_to_right}) {
      const GmmHmm m = test::random_model(4, 3, 5, type, rng, 2.0, topology);
      const auto path = dir / fmt::format("m_{}_{}.npz", to_string(type), int(topology));
      io::save_model(path, m);
      check_identical(io::load_model(path), m);
    }
  }
}

TEST_CASE("damaged, missing and foreign model files get clear errors", "[io][model]") {
  std::mt19937_64 rng(32);
  const auto dir = test::temp_dir("model_damage");
  const auto good = dir / "good.npz";
  io::save_model(good, test::random_model(3, 2, 4, CovarianceType::full, rng));
  const std::string bytes = io::read_file(good);

  const auto truncated = dir / "truncated.npz";
  io::write_file_atomically(truncated, bytes.substr(0, bytes.size() / 2));
  CHECK_THROWS_WITH(io::load_model(truncated), Catch::StartsWith(truncated.string() + ": "));

  const auto empty = dir / "empty.npz";
  io::write_file_atomically(empty, "");
  CHECK_THROWS_WITH(io::load_model(empty), Catch::StartsWith(empty.string() + ": "));

  // Flip one byte inside the stored data of a member: the CRC catches it.
  std::string flipped = bytes;
  flipped[bytes.size() / 2] = char(flipped[bytes.size() / 2] ^ 0x5a);
  const auto corrupt = dir / "corrupt.npz";
  io::write_file_atomically(corrupt, flipped);
  CHECK_THROWS_WITH(io::load_model(corrupt), Catch::StartsWith(corrupt.string() + ": "));

  CHECK_THROWS_WITH(io::load_model(dir / "missing.npz"), Catch::Contains("missing.npz: no such file"));

  // Another format version.
  io::NpzMembers members;
  io::add_model_members(members, test::random_model(2, 1, 2, CovarianceType::full, rng));
  members[0].second = io::format_npy_bytes(
      R"({"format": "avmap-gmm-hmm", "version": 99, "states": 2, "mixtures": 1, "dim": 2, "covariance": "full", "topology": "ergodic"})");
  const auto future = dir / "future.npz";
  io::write_npz(future, members);
  CHECK_THROWS_WITH(io::load_model(future), Catch::Contains("format version 99"));
  // A sequence file is not a model.
  const auto other = dir / "other.npz";
  const std::vector<double> x(4, 1.0);
  io::write_npz(other, {{"X", io::format_npy(x.data(), {2, 2})}});
  CHECK_THROWS_WITH(io::load_model(other), Catch::Contains("'meta' is missing"));
}

TEST_CASE("numpy reads model files without avmap", "[io][model][python]") {
  std::mt19937_64 rng(33);
  const auto dir = test::temp_dir("model_numpy");
  const GmmHmm m = test::random_model(3, 2, 4, CovarianceType::full, rng, 2.0, Topology::left_to_right);
  const auto path = dir / "m.npz";
  io::save_model(path, m);
  const auto script = dir / "read.py";
  const auto out = dir / "out.txt";
  io::write_file_atomically(script, R"(import json, sys
import numpy as np
z = np.load(sys.argv[1])
meta = json.loads(z["meta"].item())
k = meta["states"] * meta["mixtures"]
assert z["means"].shape == (k, meta["dim"])
assert z["covariances"].shape == (k, meta["dim"], meta["dim"])
assert np.allclose(np.exp(z["log_transition"]).sum(axis=1), 1.0)
print(meta["format"], meta["version"], meta["states"], meta["mixtures"], meta["dim"], meta["covariance"], meta["topology"])
print(repr(float(z["means"][5, 2])), repr(float(z["covariances"][4, 1, 3])), repr(float(z["log_transition"][0, 1])), repr(float(z["log_initial"][1])))
)");
  const std::string command = fmt::format("/usr/bin/python3 {} {} > {}", script.string(), path.string(), out.string());
  REQUIRE(std::system(command.c_str()) == 0);
  std::ifstream in(out);
  std::string format, covariance, topology;
  int version, states, mixtures, dim;
  in >> format >> version >> states >> mixtures >> dim >> covariance >> topology;
  CHECK(format == "avmap-gmm-hmm");
  CHECK(version == 1);
  CHECK(states == 3);
  CHECK(mixtures == 2);
  CHECK(dim == 4);
  CHECK(covariance == "full");
  CHECK(topology == "left-to-right");
  std::string mean, cov, trans, init;
  in >> mean >> cov >> trans >> init;
  CHECK(std::stod(mean) == m.means(2, 5));
  CHECK(std::stod(cov) == m.covariances[4](1, 3));
  CHECK(std::stod(trans) == m.log_transition(0, 1));
  CHECK(init == "-inf");
}
