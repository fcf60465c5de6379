// Bounded densities (TrainingOptions::bounded_densities): exact component
// log-joints only where an upper bound from the previous iteration cannot
// show them negligible.
//
// The bound. Write D_k(x) = ‖R_k (x − μ_k)‖² (R_k = L_k⁻¹, U_k = L_k L_kᵀ) for
// the squared Mahalanobis distance, so log N(x; k) = −½ (d log 2π + log|U_k| + D_k).
// Between the previous model (μ°, R°) and this one, for every x,
//   ‖R v‖ ≥ s ‖R° v‖ with s = σ_min(R L°) = 1/‖R° L‖₂ (from the largest eigenvalue of (R° L)ᵀ(R° L)),
//   ‖R° (x − μ)‖ ≥ ‖R° (x − μ°)‖ − δ,  δ = ‖R° (μ − μ°)‖ (the triangle inequality), so
//   D_k(x) ≥ s² · max(0, √D°_k(x) − δ)²,
// and any lower bound on D° gives one on D. The E-step keeps, for every frame
// it holds and every component, a lower bound on D (float, rounded down):
// the exact value where the pair was computed, the bound where it was not.
// An iteration whose previous one holds no such record (the first, or after
// BaumWelch::model_changed) computes every pair. Near convergence s → 1 and
// δ → 0, so the bound tends to the previous iteration's exact distance.
//
// The rule. Per frame t, the component with the largest bound is computed
// exactly; every other component k is computed exactly unless
//   bound(t, k) < l_t(k*) − margin,
// so a skipped pair's log-joint is provably more than `margin` below a
// computed one of the same frame. Exact pairs are computed in the Cholesky
// form, a component's frames gathered into one triangular product; a task in
// which more than a third of the pairs must be computed takes the model's own
// density kernel for all of them instead.
// Skipped pairs get log-joint −∞: the E-step's likelihood is then a lower
// bound on the exact one, and the same forward pass over the upper
// log-joints (exact where computed, the bound where skipped) an upper bound:
// exact ∈ [lower, upper] (BaumWelch reports both). The skipped posterior mass
// is at most (frames) · (e^{upper − lower} − 1). The margin bounds each skipped
// pair against its frame's best, not against the path: where the chain makes
// the frame's best component unlikely, a skipped one can matter. So BaumWelch
// recomputes every pair of a sequence whose two bounds differ by more than
// kBoundTolerance · (|lower| + frames), and its reported log-likelihood is
// within that of the exact one, sequence by sequence.
// "Provably" is up to the floating-point rounding of the quantities above;
// each distance from a log-density is lowered by 1e-8 of its magnitude plus
// 1e-6, every stored one by 1e-6 of itself (float), s² by 1e-9 + d·1e-10 and
// δ raised by d·1e-12 of itself, to cover it.
#pragma once

#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/model.hpp"
#include "avmap/kernels/linalg.hpp"

#include <span>
#include <string_view>
#include <vector>

namespace avmap::hmm {

inline constexpr double kBoundTolerance = 1e-10;

// Frames × components lower bounds on the squared Mahalanobis distances, in float.
using DistanceMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct BoundScratch {
  ScratchBuffer<double> gathered;  // n×d: one component's frames minus its mean
  ScratchBuffer<double> product;   // n×d: their whitened rows
  std::vector<std::vector<Eigen::Index>> frames;  // per component: the frames to compute
  std::vector<int> best;           // per frame: the component of largest bound
  EmissionScratch emissions;
};

class DensityBound {
 public:
  // lower[k]: the Cholesky factor of this model's component k (full covariances). previous_means and
  // previous_lower: the model whose distances the caller holds, or empty (every pair is computed).
  DensityBound(const GmmHmm& model, std::span<const Eigen::MatrixXd> lower, const Eigen::MatrixXd& previous_means,
               std::span<const Eigen::MatrixXd> previous_lower, double margin);
  // Throws avmap::Error naming `who` unless `model` has full covariances and the margin is finite and > 0.
  static void validate(const GmmHmm& model, double margin, std::string_view who);

  // For T frames: joint(t, k) = log c_k + log N(x_t; k) where computed and −∞ where skipped; upper(t, k) =
  // joint(t, k) where computed, the bound where skipped; distances (T×K) in: lower bounds on the previous
  // model's D (ignored without one), out: on this model's. `exact` is this model's density kernel, for
  // tasks that compute most pairs. Returns the pairs computed. A frame's result depends only on the
  // frames given with it and its own distances.
  Eigen::Index log_joint(const Emissions& exact, ConstRowMatrixRef frames, Eigen::Ref<DistanceMatrix> distances, RowMatrixRef joint,
                         RowMatrixRef upper, BoundScratch& scratch) const;

  // distances(t, k) from exact log-joints (T×K), as log_joint records computed pairs.
  void record_exact(ConstRowMatrixRef joint, Eigen::Ref<DistanceMatrix> distances) const;

  int components() const noexcept { return count_; }
  bool has_previous() const noexcept { return !shrink_.empty(); }
  // Per component: s² and δ of the bound (empty without a previous model).
  const std::vector<double>& shrink() const noexcept { return shrink_; }
  const std::vector<double>& shift() const noexcept { return shift_; }

 private:
  void compute(ConstRowMatrixRef frames, int component, std::span<const Eigen::Index> rows, RowMatrixRef joint, RowMatrixRef upper,
               Eigen::Ref<DistanceMatrix> distances, BoundScratch& scratch) const;

  int dim_ = 0, count_ = 0;
  double margin_ = 0.0;
  std::vector<Eigen::MatrixXd> whitening_;  // per component: R_kᵀ, upper triangular (with a previous model only)
  Eigen::MatrixXd means_;                   // d×K
  Eigen::RowVectorXd log_norm_;             // K: log c_k − ½ (d log 2π + log|U_k|)
  std::vector<double> shrink_, shift_;      // K: s², δ
};

}  // namespace avmap::hmm
