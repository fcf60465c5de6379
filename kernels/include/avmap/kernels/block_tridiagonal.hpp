// Symmetric positive definite block-tridiagonal solve by block Cholesky
// (Golub & Van Loan, Matrix Computations, 4th ed., §4.5.4): O(T·K³) time,
// O(T·K²) memory; the TK×TK matrix is never formed.
#pragma once

#include "avmap/kernels/linalg.hpp"

namespace avmap::kernels {

// Solves H x = r, where H has diagonal blocks D_t = diagonal.middleRows(t·K, K)
// (t < T) and sub-diagonal blocks H_{t+1,t} = sub.middleRows(t·K, K) (t < T−1),
// all K×K; H_{t,t+1} = H_{t+1,t}ᵀ. rhs is T×K (row t = r_t) and is overwritten
// with x. Returns false, leaving rhs unspecified, if H is not (numerically)
// positive definite.
//   L_0 L_0ᵀ = D_0;  C_t = H_{t,t−1} L_{t−1}⁻ᵀ;  L_t L_tᵀ = D_t − C_t C_tᵀ;
//   y_t = L_t⁻¹ (r_t − C_t y_{t−1});  x_t = L_t⁻ᵀ (y_t − C_{t+1}ᵀ x_{t+1}).
bool solve_block_tridiagonal(ConstRowMatrixRef diagonal, ConstRowMatrixRef sub, RowMatrixRef rhs);

}  // namespace avmap::kernels
