#include "avmap/kernels/regularize.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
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

TEST_CASE("the additive, eigenvalue and shrinkage regularisers do what SPEC 1.6 says", "[kernels][regularize]") {
  // A nearly singular 3×3 covariance: strong correlation between dimensions 0 and 1.
  Eigen::MatrixXd u(3, 3);
  u << 1.0, 0.999, 0.1, 0.999, 1.0, 0.1, 0.1, 0.1, 2.0;
  const Eigen::VectorXd global = (Eigen::VectorXd(3) << 1.0, 2.0, 4.0).finished();
  CovarianceRegularization r;
  r.relative_floor = 0.05;

  r.method = RegularizationMethod::additive;
  Eigen::MatrixXd a = u;
  regularize_covariance(a, global, r);
  CHECK((a - u).isApprox(Eigen::MatrixXd((0.05 * global).asDiagonal())));

  r.method = RegularizationMethod::eigen;
  Eigen::MatrixXd e = u;
  CHECK(regularize_covariance(e, global, r) == 1);  // only the smallest eigenvalue (≈ 0.001) is below 0.05
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(e);
  CHECK(solver.eigenvalues().minCoeff() == Approx(0.05));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> before(u);
  CHECK(solver.eigenvalues().maxCoeff() == Approx(before.eigenvalues().maxCoeff()));  // the others are kept
  CHECK((solver.eigenvectors().col(2).cwiseAbs() - before.eigenvectors().col(2).cwiseAbs()).norm() < 1e-9);
  Eigen::MatrixXd well = Eigen::MatrixXd::Identity(3, 3);
  CHECK(regularize_covariance(well, global, r) == 0);
  CHECK(well == Eigen::MatrixXd::Identity(3, 3));

  r.method = RegularizationMethod::shrink;
  r.shrinkage_frames = 30.0;
  Eigen::MatrixXd s = u;
  regularize_covariance(s, global, r, 90.0);  // ρ = 30 / (90 + 30) = 1/4
  CHECK(s.diagonal() == u.diagonal());
  CHECK(s(0, 1) == Approx(0.75 * 0.999));
  CHECK(s(1, 2) == Approx(0.75 * 0.1));
  Eigen::MatrixXd lots = u;
  regularize_covariance(lots, global, r, 1e9);  // ρ → 0 as the data grow
  CHECK((lots - u).cwiseAbs().maxCoeff() < 1e-7);
}

TEST_CASE("regularisation specs round-trip as text and bad ones are named", "[kernels][regularize]") {
  for (const char* text : {"vfloor:0.001", "additive:0.01", "eigen:0.02", "shrink:0.001:100"}) {
    CAPTURE(text);
    const CovarianceRegularization r = parse_regularization(text, "test");
    CHECK(to_string(r) == text);
  }
  CHECK(parse_regularization("eigen", "test").relative_floor == 1e-3);
  CHECK_THROWS_WITH(parse_regularization("ridge:1", "sweep"), Catch::Contains("unknown covariance regularisation 'ridge'"));
  CHECK_THROWS_WITH(parse_regularization("eigen:-1", "sweep"), Catch::Contains("non-negative number"));
  CHECK_THROWS_WITH(parse_regularization("shrink:0.001", "sweep"), Catch::Contains("shrink:FLOOR:TAU"));
  CHECK_THROWS_WITH(parse_regularization("eigen:0.1:3", "sweep"), Catch::Contains("METHOD[:FLOOR]"));
}
