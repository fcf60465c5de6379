#include "avmap/kernels/block_tridiagonal.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include <vector>

namespace avmap::kernels {

bool solve_block_tridiagonal(ConstRowMatrixRef diagonal, ConstRowMatrixRef sub, RowMatrixRef rhs) {
  const Eigen::Index k = rhs.cols();
  const Eigen::Index t_count = rhs.rows();
  // Checked in every build: wrong shapes would be read out of bounds.
  if (diagonal.rows() != t_count * k || diagonal.cols() != k)
    fail("solve_block_tridiagonal: the diagonal blocks are {}×{}, expected {}×{} ({} blocks of {}×{})", diagonal.rows(), diagonal.cols(),
         t_count * k, k, t_count, k, k);
  if (sub.rows() != std::max<Eigen::Index>(t_count - 1, 0) * k || (t_count > 1 && sub.cols() != k))
    fail("solve_block_tridiagonal: the sub-diagonal blocks are {}×{}, expected {}×{}", sub.rows(), sub.cols(),
         std::max<Eigen::Index>(t_count - 1, 0) * k, k);
  if (t_count == 0) return true;
  std::vector<Eigen::MatrixXd> lower(static_cast<std::size_t>(t_count)), coupling(static_cast<std::size_t>(t_count));
  for (Eigen::Index t = 0; t < t_count; ++t) {
    Eigen::MatrixXd schur = diagonal.middleRows(t * k, k);
    if (t > 0) {
      // C_t = H_{t,t−1} L_{t−1}⁻ᵀ, i.e. C_t L_{t−1}ᵀ = H_{t,t−1}.
      Eigen::MatrixXd c = sub.middleRows((t - 1) * k, k);
      lower[std::size_t(t - 1)].transpose().triangularView<Eigen::Upper>().solveInPlace<Eigen::OnTheRight>(c);
      coupling[std::size_t(t)] = c;
      schur.noalias() -= c * c.transpose();
    }
    const auto llt = try_cholesky(schur);
    if (!llt) return false;
    lower[std::size_t(t)] = llt->matrixL();
  }
  // Forward substitution: y_t = L_t⁻¹ (r_t − C_t y_{t−1}).
  for (Eigen::Index t = 0; t < t_count; ++t) {
    Eigen::VectorXd r = rhs.row(t).transpose();
    if (t > 0) r.noalias() -= coupling[std::size_t(t)] * rhs.row(t - 1).transpose();
    lower[std::size_t(t)].triangularView<Eigen::Lower>().solveInPlace(r);
    rhs.row(t) = r.transpose();
  }
  // Back substitution: x_t = L_t⁻ᵀ (y_t − C_{t+1}ᵀ x_{t+1}).
  for (Eigen::Index t = t_count - 1; t >= 0; --t) {
    Eigen::VectorXd y = rhs.row(t).transpose();
    if (t + 1 < t_count) y.noalias() -= coupling[std::size_t(t + 1)].transpose() * rhs.row(t + 1).transpose();
    lower[std::size_t(t)].transpose().triangularView<Eigen::Upper>().solveInPlace(y);
    rhs.row(t) = y.transpose();
  }
  return true;
}

}  // namespace avmap::kernels
