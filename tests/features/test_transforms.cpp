#include "avmap/features/audio_features.hpp"
#include "avmap/features/transforms.hpp"

#include "avmap/io/audio.hpp"
#include "avmap/kernels/error.hpp"

#include <Eigen/Dense>
#include <catch2/catch.hpp>

#include <random>

using namespace avmap;
using namespace avmap::features;

TEST_CASE("context stacks a(k−5), a(k), a(k+5) with clamped edges", "[features][transforms]") {
  RowMatrix a(12, 2);
  for (int t = 0; t < 12; ++t) a(t, 0) = t, a(t, 1) = 100 + t;
  const RowMatrix c = with_context(a, 5);
  REQUIRE(c.cols() == 6);
  CHECK(c.row(0) == (Eigen::RowVectorXd(6) << 0, 100, 0, 100, 5, 105).finished());
  CHECK(c.row(7) == (Eigen::RowVectorXd(6) << 2, 102, 7, 107, 11, 111).finished());
  CHECK(c.row(11) == (Eigen::RowVectorXd(6) << 6, 106, 11, 111, 11, 111).finished());
}

TEST_CASE("COMB has 150 dimensions and each set the paper's size", "[features][transforms]") {
  const io::Audio audio = io::read_audio("/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0870.wav", 16000.0);
  const Eigen::Index frames = frame_count(audio.samples.size(), audio.sample_rate, 60.0);
  const AudioFeatures f = compute_audio_features(audio.samples, audio.sample_rate, frames);
  CHECK(feature_matrix(f, FeatureSet::pp, true).cols() == 6);
  for (auto s : {FeatureSet::lpc, FeatureSet::lsf, FeatureSet::mfcc, FeatureSet::pcbf}) {
    CHECK(feature_matrix(f, s, true).cols() == 36);
    CHECK(feature_matrix(f, s, false).cols() == 12);
  }
  const RowMatrix comb = feature_matrix(f, FeatureSet::comb, true);
  CHECK(comb.cols() == 150);
  CHECK(comb.rows() == frames);
  CHECK(comb.allFinite());
  const RowMatrix plain = feature_matrix(f, FeatureSet::comb, false);
  CHECK(plain.cols() == 50);
  CHECK(plain.leftCols(2) == f.pp);  // PP, then LPC, … without the context taps
  CHECK(plain.middleCols(2, 12) == f.lpc);
  CHECK_THROWS_WITH(parse_feature_set("plp", "train"), Catch::Contains("unknown feature set 'plp'"));
}

TEST_CASE("LDA recovers the discriminant subspace of data with known class structure", "[features][transforms]") {
  // 4 classes whose means differ only in a 2-D subspace of 8-D space; large
  // within-class variance along other directions.
  std::mt19937_64 rng(81);
  std::normal_distribution<double> normal;
  const int d = 8, n = 8000;
  const Eigen::MatrixXd basis = Eigen::MatrixXd::Random(d, d).householderQr().householderQ();
  const Eigen::MatrixXd discriminant = basis.leftCols(2);
  Eigen::MatrixXd class_means(4, 2);
  class_means << 0, 0, 3, 0, 0, 3, 3, 3;
  Eigen::VectorXd spread(d);
  spread << 1, 1, 5, 5, 3, 2, 4, 6;  // noise along the basis directions
  RowMatrix x(n, d);
  std::vector<int> labels(n);
  for (int i = 0; i < n; ++i) {
    labels[std::size_t(i)] = i % 4;
    Eigen::VectorXd z(d);
    for (int k = 0; k < d; ++k) z(k) = spread(k) * normal(rng);
    z.head(2) += class_means.row(i % 4).transpose();
    x.row(i) = (basis * z).transpose();
  }
  const LinearDiscriminant lda = LinearDiscriminant::fit(x, labels, 2);
  // Compare subspaces through their orthogonal projectors.
  const Eigen::MatrixXd q = lda.projection.householderQr().householderQ() * Eigen::MatrixXd::Identity(d, 2);
  const Eigen::MatrixXd difference = q * q.transpose() - discriminant * discriminant.transpose();
  CHECK(difference.norm() < 0.05);
  CHECK(lda.eigenvalues(0) >= lda.eigenvalues(1));
  // Unit within-class variance of the projected data.
  const RowMatrix y = lda.apply(x);
  Eigen::MatrixXd within = Eigen::MatrixXd::Zero(2, 2);
  for (int c = 0; c < 4; ++c) {
    RowMatrix members(n / 4, 2);
    for (int i = 0, r = 0; i < n; ++i) if (labels[std::size_t(i)] == c) members.row(r++) = y.row(i);
    const RowMatrix centred = members.rowwise() - members.colwise().mean();
    within += centred.transpose() * centred;
  }
  CHECK((within / n - Eigen::MatrixXd::Identity(2, 2)).norm() < 1e-6);
  CHECK_THROWS_AS(LinearDiscriminant::fit(x, std::vector<int>(n, 0), 2), avmap::Error);
}

TEST_CASE("PCA keeps the largest-variance directions and back-projects in least squares", "[features][transforms]") {
  std::mt19937_64 rng(82);
  std::normal_distribution<double> normal;
  RowMatrix x(2000, 5);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    const double a = 3 * normal(rng), b = normal(rng);
    x.row(i) << a, 2 * a + 0.01 * normal(rng), b, -b + 0.01 * normal(rng), 10 + 0.01 * normal(rng);
  }
  const PrincipalComponents pca = PrincipalComponents::fit({x}, 2);
  CHECK(pca.explained > 0.9999);
  const RowMatrix back = pca.back_project(pca.project(x));
  CHECK((back - x).cwiseAbs().maxCoeff() < 0.1);
  CHECK((pca.components.transpose() * pca.components - Eigen::MatrixXd::Identity(2, 2)).norm() < 1e-12);
  const Normalizer norm = Normalizer::fit({x});
  const RowMatrix z = norm.apply(x);
  CHECK(z.colwise().mean().cwiseAbs().maxCoeff() < 1e-9);
  CHECK((z.colwise().squaredNorm() / double(z.rows())).array().sqrt().isApprox(Eigen::RowVectorXd::Ones(5).array(), 1e-12));
}

TEST_CASE("LDA to 10 dimensions with classes from k-means of the visual vectors", "[features][transforms]") {
  // Audio (150-D) carries the visual position linearly in a few directions.
  std::mt19937_64 rng(83);
  std::normal_distribution<double> normal;
  const int n = 3000;
  RowMatrix visual(n, 4), audio(n, 150);
  const Eigen::MatrixXd mixing = Eigen::MatrixXd::Random(4, 150);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 4; ++k) visual(i, k) = normal(rng);
    for (int k = 0; k < 150; ++k) audio(i, k) = normal(rng);
    audio.row(i) += 2.0 * visual.row(i) * mixing;
  }
  const LinearDiscriminant lda = LinearDiscriminant::fit_to_visual(audio, visual, 10, 32, 1);
  const RowMatrix y = lda.apply(audio);
  CHECK(y.cols() == 10);
  // The leading discriminants recover the visual signal: a linear fit of the
  // visual vector from the 10 LDA dimensions explains most of its variance.
  Eigen::MatrixXd design(n, 11);
  design << y, Eigen::VectorXd::Ones(n);
  const Eigen::MatrixXd fit = design.colPivHouseholderQr().solve(visual);
  const double explained = 1.0 - (design * fit - visual).squaredNorm() / (visual.rowwise() - visual.colwise().mean()).squaredNorm();
  CHECK(explained > 0.9);
  CHECK_THROWS_AS(LinearDiscriminant::fit_to_visual(audio, visual.topRows(10), 10), avmap::Error);
}
