#include "avmap/kernels/regularize.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Cholesky>
#include <catch2/catch.hpp>

using namespace avmap::kernels;

TEST_CASE("the relative floor and the diagonal prior act on the diagonal", "[kernels][regularize]") {
  Eigen::MatrixXd u(2, 2);
  u << 1e-6, 0.0, 0.0, 4.0;
  const Eigen::VectorXd global = Eigen::VectorXd::Constant(2, 2.0);
  CHECK(regularize_covariance(u, global, {0.01, 0.0}) == 1);
  CHECK(u(0, 0) == 0.02);
  CHECK(u(1, 1) == 4.0);
  regularize_covariance(u, global, {0.0, 0.5});
  CHECK(u(0, 0) == Approx(0.52));
  CHECK(u(1, 1) == Approx(4.5));
  Eigen::VectorXd v(2);
  v << 0.0, 3.0;
  CHECK(regularize_variances(v, global, {0.1, 0.0}) == 1);
  CHECK(v(0) == Approx(0.2));
}

TEST_CASE("factor_covariance recovers from singular covariances", "[kernels][regularize]") {
  // A duplicated dimension: rank 2 of 3.
  Eigen::MatrixXd u(3, 3);
  u << 2.0, 2.0, 0.3, 2.0, 2.0, 0.3, 0.3, 0.3, 1.0;
  const Eigen::MatrixXd original = u;
  const CovarianceFactor f = factor_covariance(u);
  CHECK(f.jitter > 0.0);
  CHECK(f.lower.allFinite());
  CHECK((f.lower * f.lower.transpose() - u).norm() < 1e-10 * u.norm());
  CHECK((u - original - f.jitter * Eigen::MatrixXd::Identity(3, 3)).norm() < 1e-15);
  // A constant (zero-variance) dimension.
  Eigen::MatrixXd z = Eigen::MatrixXd::Zero(2, 2);
  z(1, 1) = 1.0;
  CHECK(factor_covariance(z).jitter > 0.0);
  // A healthy covariance is left alone.
  Eigen::MatrixXd good = Eigen::MatrixXd::Identity(4, 4);
  CHECK(factor_covariance(good).jitter == 0.0);
  // Non-finite input is an error.
  Eigen::MatrixXd bad = Eigen::MatrixXd::Identity(2, 2);
  bad(0, 1) = std::nan("");
  CHECK_THROWS_AS(factor_covariance(bad), avmap::Error);
  Eigen::VectorXd var(3);
  var << 1.0, 0.0, -1.0;
  CHECK(repair_variances(var) == 2);
  CHECK((var.array() > 0.0).all());
}

TEST_CASE("one Cholesky routine: sound factors pass, singular and indefinite matrices are named", "[kernels][regularize]") {
  Eigen::MatrixXd spd(2, 2), singular(2, 2), indefinite(2, 2);
  spd << 2, 1, 1, 2;
  singular << 1, 1, 1, 1;
  indefinite << 1, 2, 2, 1;
  CHECK(avmap::kernels::try_cholesky(spd).has_value());
  CHECK_FALSE(avmap::kernels::try_cholesky(singular).has_value());
  CHECK_FALSE(avmap::kernels::try_cholesky(indefinite).has_value());
  CHECK_FALSE(avmap::kernels::try_cholesky(Eigen::MatrixXd::Constant(2, 2, std::nan(""))).has_value());
  const auto llt = avmap::kernels::cholesky(spd, "t");
  CHECK((llt.matrixL().toDenseMatrix() * llt.matrixL().toDenseMatrix().transpose() - spd).norm() < 1e-12);
  CHECK_THROWS_WITH(avmap::kernels::cholesky(singular, "model: covariance 3"), Catch::Contains("model: covariance 3: not positive definite"));
}
