#include "avmap/io/mapper_file.hpp"

#include "avmap/features/synthetic.hpp"
#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

using namespace avmap;

TEST_CASE("mapper files round-trip to identical predictions", "[io][mapper]") {
  features::SyntheticOptions g;
  g.sequences = 4;
  g.length = 80;
  const auto data = features::make_synthetic(g);
  const auto audio = hmm::SequenceSet::concatenate(data.audio), visual = hmm::SequenceSet::concatenate(data.visual);
  const auto dir = test::temp_dir("mapper_roundtrip");
  for (auto method : {hmm::MappingMethod::rhmm, hmm::MappingMethod::lms, hmm::MappingMethod::hmmi}) {
    hmm::MapperOptions o;
    o.method = method;
    o.states = 4;
    const hmm::CrossModalHmm m = hmm::train_mapper(audio, visual, o);
    const auto path = dir / fmt::format("{}.npz", hmm::to_string(method));
    io::save_mapper(path, m);
    const hmm::CrossModalHmm back = io::load_mapper(path);
    CHECK(back.method == method);
    CHECK(back.synthesize(data.audio[0]) == m.synthesize(data.audio[0]));
  }
  // A GMM-HMM model file is not a mapper.
  std::mt19937_64 rng(1);
  const auto model_path = dir / "model.npz";
  io::save_model(model_path, test::random_model(2, 1, 2, hmm::CovarianceType::full, rng));
  CHECK_THROWS_WITH(io::load_mapper(model_path), Catch::Contains("not an avmap mapper"));
}
