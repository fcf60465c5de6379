// The maximum-likelihood trajectory under per-frame Gaussians on
// y_t = [v_t; v_t − v_{t−1}] (R-HMM's eq. 3 and the MLPG mappers' M-step,
// SPEC §1.5), and the frames y of a trajectory. Private to hmm/.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <functional>
#include <string_view>

namespace avmap::hmm::detail {

// Frame t's P_t (2K×2K, symmetric) and b_t (2K), into the given (sized) p and b.
using FrameTerms = std::function<void(Eigen::Index t, Eigen::MatrixXd& p, Eigen::VectorXd& b)>;

// argmax_v Σ_t (−½ y_tᵀ P_t y_t + y_tᵀ b_t) (b_t = P_t μ_t for N(μ_t, P_t⁻¹)), the block-tridiagonal SPD
// system (Wᵀ P W) v = Wᵀ b in O(T·K³). Without `previous`, Δv_0 = 0 (y_0 = [v_0; 0]); with it, the frame
// before the first is fixed there (a stream's window) and Δv_0 = v_0 − previous.
RowMatrix delta_trajectory(int kv, Eigen::Index t_count, const Eigen::RowVectorXd* previous, const FrameTerms& frame,
                           std::string_view who);

// y_t = [v_t; v_t − v_{t−1}] (T×2K) with Δv_0 = 0, or v_0 − previous where the frame before is given.
RowMatrix delta_frames(ConstRowMatrixRef visual, const Eigen::RowVectorXd* previous);

}  // namespace avmap::hmm::detail
