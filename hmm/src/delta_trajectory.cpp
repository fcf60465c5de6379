// The trajectory solve of R-HMM and the MLPG mappers (delta_trajectory.hpp).
#include "delta_trajectory.hpp"

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/kernels/block_tridiagonal.hpp"
#include "avmap/kernels/error.hpp"

#include <algorithm>

namespace avmap::hmm::detail {

RowMatrix delta_trajectory(int kv, Eigen::Index t_count, const Eigen::RowVectorXd* previous, const FrameTerms& frame,
                           std::string_view who) {
  if (t_count == 0) fail("{}: no frames", who);
  if (previous && previous->size() != kv) fail("{}: the previous frame has {} values, expected {}", who, previous->size(), kv);
  // o_t = E v_t + F v_{t−1}, E = [I; I], F = [0; −I] (t ≥ 1); o_0 = [I; 0] v_0, or with the frame before
  // fixed at p, o_0 = E v_0 + F p. With P = [A B; Bᵀ C] and b = [g_p; g_d]:
  //   EᵀPE = A + B + Bᵀ + C, FᵀPF = C, EᵀPF = −(B + C), [I; 0]ᵀP[I; 0] = A,
  //   Eᵀb = g_p + g_d, Fᵀb = −g_d, [I; 0]ᵀb = g_p; with p fixed, frame 0 adds (B + C) p to its right side.
  RowMatrix diagonal = RowMatrix::Zero(t_count * kv, kv);
  RowMatrix sub = RowMatrix::Zero(std::max<Eigen::Index>(t_count - 1, 0) * kv, kv);
  RowMatrix rhs = RowMatrix::Zero(t_count, kv);
  Eigen::MatrixXd p(2 * kv, 2 * kv);
  Eigen::VectorXd b(2 * kv);
  for (Eigen::Index t = 0; t < t_count; ++t) {
    frame(t, p, b);
    const auto a = p.topLeftCorner(kv, kv);
    const auto bb = p.topRightCorner(kv, kv);
    const auto c = p.bottomRightCorner(kv, kv);
    const auto gp = b.head(kv);
    const auto gd = b.tail(kv);
    if (t == 0 && !previous) {
      diagonal.topRows(kv) += a;
      rhs.row(0) += gp.transpose();
      continue;
    }
    diagonal.middleRows(t * kv, kv) += a + bb + bb.transpose() + c;
    rhs.row(t) += (gp + gd).transpose();
    if (t == 0) {
      rhs.row(0) += *previous * (bb + c).transpose();
      continue;
    }
    diagonal.middleRows((t - 1) * kv, kv) += c;
    sub.middleRows((t - 1) * kv, kv) = -(bb + c);
    rhs.row(t - 1) -= gd.transpose();
  }
  if (!kernels::solve_block_tridiagonal(diagonal, sub, rhs)) fail("{}: the trajectory system is not positive definite", who);
  return rhs;
}

RowMatrix delta_frames(ConstRowMatrixRef visual, const Eigen::RowVectorXd* previous) {
  RowMatrix y = with_deltas(visual);
  if (previous) y.row(0).tail(visual.cols()) = visual.row(0) - *previous;
  return y;
}

}  // namespace avmap::hmm::detail
