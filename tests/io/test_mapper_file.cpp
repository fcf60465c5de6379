#include "avmap/io/mapper_file.hpp"
#include "avmap/io/transform_file.hpp"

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
  for (auto method : hmm::kMappingMethods) {
    hmm::MapperOptions o;
    o.method = method;
    o.states = 4;
    o.training.regularization.method = kernels::RegularizationMethod::shrink;  // recorded in the file
    o.training.regularization.shrinkage_frames = 50.0;
    const hmm::CrossModalHmm m = hmm::train_mapper(audio, visual, o);
    const auto path = dir / fmt::format("{}.npz", hmm::to_string(method));
    io::save_mapper(path, m);
    const hmm::CrossModalHmm back = io::load_mapper(path);
    CHECK(back.method == method);
    CHECK(back.regularization == o.training.regularization);
    CHECK(back.synthesize(data.audio[0]) == m.synthesize(data.audio[0]));
  }
  // A GMM-HMM model file is not a mapper.
  std::mt19937_64 rng(1);
  const auto model_path = dir / "model.npz";
  io::save_model(model_path, test::random_model(2, 1, 2, hmm::CovarianceType::full, rng));
  CHECK_THROWS_WITH(io::load_mapper(model_path), Catch::Contains("not an avmap mapper"));
}

TEST_CASE("fitted transforms round-trip through .npz members", "[io][transforms]") {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  RowMatrix x(400, 6), v(400, 3);
  for (Eigen::Index i = 0; i < x.size(); ++i) x.data()[i] = normal(rng);
  for (Eigen::Index i = 0; i < v.size(); ++i) v.data()[i] = normal(rng);
  x.leftCols(3) += 2.0 * v;
  const auto norm = features::Normalizer::fit({x});
  const auto lda = features::LinearDiscriminant::fit_to_visual(x, v, 2, 8, 1);
  const auto pca = features::PrincipalComponents::fit({v}, 2);
  io::NpzMembers members;
  io::add_members(members, norm, "audio/");
  io::add_members(members, lda, "audio/");
  io::add_members(members, pca, "visual/");
  const auto path = test::temp_dir("transforms") / "t.npz";
  io::write_npz(path, members);
  const auto arrays = io::read_npz(path);
  CHECK(io::normalizer_from(arrays, "audio/", "t").apply(x) == norm.apply(x));
  CHECK(io::lda_from(arrays, "audio/", "t").apply(x) == lda.apply(x));
  const auto back = io::pca_from(arrays, "visual/", "t");
  CHECK(back.project(v) == pca.project(v));
  CHECK(back.explained == pca.explained);
  CHECK_THROWS_WITH(io::pca_from(arrays, "audio/", "t.npz"), Catch::Contains("t.npz: transform member 'audio/pca_mean' is missing"));
}
