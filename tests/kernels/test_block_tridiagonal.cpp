#include "avmap/kernels/block_tridiagonal.hpp"

#include "test_support.hpp"

#include <Eigen/Dense>
#include <catch2/catch.hpp>

using namespace avmap;

TEST_CASE("block-tridiagonal solve equals a dense solve", "[kernels][block_tridiagonal]") {
  std::mt19937_64 rng(51);
  for (int k : {1, 2, 4}) {
    for (int t_count : {1, 2, 5, 17}) {
      INFO("K = " << k << ", T = " << t_count);
      // H = Bᵀ B + I for a random block-bidiagonal B is SPD block-tridiagonal.
      Eigen::MatrixXd b = Eigen::MatrixXd::Zero(t_count * k, t_count * k);
      std::normal_distribution<double> normal;
      for (int t = 0; t < t_count; ++t)
        for (int r = 0; r < k; ++r)
          for (int c = 0; c < k; ++c) {
            b(t * k + r, t * k + c) = normal(rng);
            if (t > 0) b(t * k + r, (t - 1) * k + c) = normal(rng);
          }
      const Eigen::MatrixXd h = b.transpose() * b + Eigen::MatrixXd::Identity(t_count * k, t_count * k);
      RowMatrix diagonal(t_count * k, k), sub(std::max(t_count - 1, 0) * k, k), rhs(t_count, k);
      for (int t = 0; t < t_count; ++t) {
        diagonal.middleRows(t * k, k) = h.block(t * k, t * k, k, k);
        if (t + 1 < t_count) sub.middleRows(t * k, k) = h.block((t + 1) * k, t * k, k, k);
        for (int c = 0; c < k; ++c) rhs(t, c) = normal(rng);
      }
      const Eigen::VectorXd r = Eigen::Map<const Eigen::VectorXd>(RowMatrix(rhs).data(), t_count * k);
      const Eigen::VectorXd dense = h.ldlt().solve(r);
      REQUIRE(kernels::solve_block_tridiagonal(diagonal, sub, rhs));
      const Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(rhs.data(), t_count * k);
      CHECK((x - dense).norm() <= 1e-11 * dense.norm());
    }
  }
  // A matrix that is not positive definite is reported.
  RowMatrix diagonal = -RowMatrix::Identity(2, 2), sub(0, 2), rhs = RowMatrix::Ones(1, 2);
  CHECK_FALSE(kernels::solve_block_tridiagonal(diagonal, sub, rhs));
}

TEST_CASE("block-tridiagonal shapes are checked in release builds too", "[kernels][block_tridiagonal]") {
  RowMatrix diagonal = RowMatrix::Identity(6, 2), sub = RowMatrix::Zero(4, 2), rhs = RowMatrix::Ones(3, 2);
  diagonal.middleRows(2, 2).setIdentity();
  diagonal.middleRows(4, 2).setIdentity();
  CHECK(avmap::kernels::solve_block_tridiagonal(diagonal, sub, rhs));
  RowMatrix short_rhs = RowMatrix::Ones(4, 2);
  CHECK_THROWS_WITH(avmap::kernels::solve_block_tridiagonal(diagonal, sub, short_rhs), Catch::Contains("the diagonal blocks are 6×2, expected 8×2"));
  RowMatrix short_sub = RowMatrix::Zero(2, 2);
  CHECK_THROWS_WITH(avmap::kernels::solve_block_tridiagonal(diagonal, short_sub, rhs), Catch::Contains("sub-diagonal blocks are 2×2, expected 4×2"));
}
