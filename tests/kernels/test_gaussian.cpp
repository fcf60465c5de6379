// Batched Gaussian log-density kernels against a per-frame LLT solve.
#include "avmap/kernels/gaussian.hpp"

#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <Eigen/Cholesky>
#include <catch2/catch.hpp>

using namespace avmap;
using namespace avmap::kernels;

namespace {
struct Case {
  Eigen::MatrixXd means;
  std::vector<Eigen::MatrixXd> covariances, lower;
  RowMatrix frames;
};

Case make_case(int d, int k, int t, double offset, std::mt19937_64& rng) {
  Case c;
  std::normal_distribution<double> normal;
  c.means.resize(d, k);
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < d; ++i) c.means(i, j) = offset + normal(rng);
  for (int j = 0; j < k; ++j) {
    c.covariances.push_back(test::random_spd(d, rng, 0.3, 0.3));
    c.lower.emplace_back(Eigen::LLT<Eigen::MatrixXd>(c.covariances.back()).matrixL());
  }
  c.frames.resize(t, d);
  for (int r = 0; r < t; ++r)
    for (int i = 0; i < d; ++i) c.frames(r, i) = offset + 1.5 * normal(rng);
  return c;
}

double max_relative_error(const RowMatrix& got, const Case& c) {
  double worst = 0.0;
  for (Eigen::Index t = 0; t < c.frames.rows(); ++t)
    for (Eigen::Index k = 0; k < c.means.cols(); ++k) {
      const double ref = reference::gaussian_log_density(c.frames.row(t).transpose(), c.means.col(k),
                                                         c.covariances[std::size_t(k)]);
      worst = std::max(worst, std::abs(got(t, k) - ref) / (1.0 + std::abs(ref)));
    }
  return worst;
}
}  // namespace

TEST_CASE("Cholesky and natural-parameter forms equal the direct log-density", "[kernels][gaussian]") {
  std::mt19937_64 rng(3);
  test::Scratch w;
  // d = 40 and 70: the natural form's features come in several chunks.
  for (int d : {1, 3, 14, 40, 70}) {
    for (int k : {1, 5, 24}) {
      for (double offset : {0.0, 50.0}) {
        INFO("d = " << d << ", K = " << k << ", offset " << offset);
        const Case c = make_case(d, k, 300, offset, rng);  // 300: not a multiple of the frame block
        RowMatrix cholesky(300, k), natural(300, k);
        CholeskyGaussians(c.means, c.lower).log_densities(c.frames, cholesky, w);
        NaturalGaussians(c.means, c.lower).log_densities(c.frames, natural, w);
        CHECK(max_relative_error(cholesky, c) < 1e-11);
        CHECK(max_relative_error(natural, c) < 1e-9);
      }
    }
  }
}

TEST_CASE("the natural form in single precision stays within float rounding of the direct log-density", "[kernels][gaussian]") {
  std::mt19937_64 rng(5);
  test::Scratch w;
  for (int d : {3, 14, 40}) {
    for (int k : {5, 24}) {
      INFO("d = " << d << ", K = " << k);
      const Case c = make_case(d, k, 300, 10.0, rng);
      RowMatrix exact(300, k), single(300, k);
      NaturalGaussians(c.means, c.lower).log_densities(c.frames, exact, w);
      const NaturalGaussians fast(c.means, c.lower, Precision::single_precision);
      CHECK(fast.precision() == Precision::single_precision);
      fast.log_densities(c.frames, single, w);
      const double error = max_relative_error(single, c);
      CHECK(error < 1e-4);
      CHECK(error > 1e-12);  // the float path is the one that ran
      CHECK(max_relative_error(exact, c) < 1e-9);
    }
  }
  CHECK(parse_precision("single", "test") == Precision::single_precision);
  CHECK_THROWS_WITH(parse_precision("half", "test"), Catch::Contains("unknown precision 'half'"));
}

TEST_CASE("diagonal Gaussians equal the full form with a diagonal covariance", "[kernels][gaussian]") {
  std::mt19937_64 rng(5);
  test::Scratch w;
  for (int d : {1, 7, 17}) {
    Case c = make_case(d, 6, 130, 10.0, rng);
    Eigen::MatrixXd variances(d, 6);
    for (int j = 0; j < 6; ++j) {
      variances.col(j) = c.covariances[std::size_t(j)].diagonal();
      c.covariances[std::size_t(j)] = variances.col(j).asDiagonal();
    }
    RowMatrix out(130, 6);
    DiagonalGaussians(c.means, variances).log_densities(c.frames, out, w);
    CHECK(max_relative_error(out, c) < 1e-11);
  }
}

TEST_CASE("Gaussian caches reject inconsistent input", "[kernels][gaussian]") {
  Eigen::MatrixXd means = Eigen::MatrixXd::Zero(3, 2);
  std::vector<Eigen::MatrixXd> lower(1, Eigen::MatrixXd::Identity(3, 3));
  CHECK_THROWS_AS(CholeskyGaussians(means, lower), avmap::Error);
  lower.push_back(-Eigen::MatrixXd::Identity(3, 3));
  CHECK_THROWS_AS(NaturalGaussians(means, lower), avmap::Error);
  CHECK_THROWS_AS(DiagonalGaussians(means, Eigen::MatrixXd::Zero(3, 2)), avmap::Error);
}

TEST_CASE("Gaussian caches refuse wrongly sized outputs in release builds too", "[kernels][gaussian]") {
  const Eigen::MatrixXd means = Eigen::MatrixXd::Zero(3, 2);
  const std::vector<Eigen::MatrixXd> lower(2, Eigen::MatrixXd::Identity(3, 3));
  const RowMatrix frames = RowMatrix::Random(5, 3);
  RowMatrix out(5, 2), wrong(4, 2);
  test::Scratch w;
  const CholeskyGaussians cholesky(means, lower);
  const NaturalGaussians natural(means, lower);
  const DiagonalGaussians diagonal(means, Eigen::MatrixXd::Ones(3, 2));
  CHECK_NOTHROW(cholesky.log_densities(frames, out, w));
  CHECK_THROWS_WITH(cholesky.log_densities(frames, wrong, w), Catch::Contains("the output is 4×2, expected 5×2"));
  CHECK_THROWS_WITH(natural.log_densities(frames, wrong, w), Catch::Contains("NaturalGaussians::log_densities"));
  CHECK_THROWS_WITH(diagonal.log_densities(RowMatrix::Random(5, 2), out, w), Catch::Contains("frames have 2 dimensions, the Gaussians 3"));
}
