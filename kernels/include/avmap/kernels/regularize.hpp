// Covariance regularization and a Cholesky factorisation that recovers
// from (numerically) singular covariances.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <optional>
#include <string>
#include <string_view>

namespace avmap::kernels {

// How an M-step's covariance is kept from overfitting (SPEC §1.6), with f =
// relative_floor and g the global per-dimension variance of the data:
//   vfloor    HTK's vFloor (HTK Book §8.2): U_ii ← max(U_ii, f·g_i);
//   additive  U ← U + f·diag(g);
//   eigen     every eigenvalue of U raised to at least f·min_i g_i;
//   shrink    U ← (1 − ρ) U + ρ diag(U), ρ = τ / (n + τ) for a component
//             of occupancy n (a MAP prior of τ pseudo-frames whose
//             covariance is U's own diagonal: ρ falls as the data grow),
//             then the vFloor.
// diagonal_prior is added to every diagonal entry afterwards in all four.
// For diagonal covariances: vfloor and shrink floor each variance at f·g_i,
// additive adds f·g_i, eigen floors at f·min g.
enum class RegularizationMethod { vfloor, additive, eigen, shrink };
std::string_view to_string(RegularizationMethod method) noexcept;
// "vfloor" | "additive" | "eigen" | "shrink"; throws naming `who`.
RegularizationMethod parse_regularization_method(std::string_view text, std::string_view who);

struct CovarianceRegularization {
  double relative_floor = 1e-3;  // f
  // An absolute amount added to every diagonal entry, as hmmlearn's
  // min_covar (default 1e-3 there) and the MATLAB HMM toolbox's cov_prior
  // (0.01 there). 0 here by default.
  double diagonal_prior = 0.0;
  RegularizationMethod method = RegularizationMethod::vfloor;
  double shrinkage_frames = 0.0;  // τ (shrink)
  bool operator==(const CovarianceRegularization&) const = default;
};

// "vfloor:0.001", "eigen:0.01", "shrink:0.001:100": method, floor f and (for
// shrink) τ; the diagonal prior is not part of it. The parse takes "method"
// alone (f = 1e-3) and throws naming `who` on anything else.
std::string to_string(const CovarianceRegularization& regularization);
CovarianceRegularization parse_regularization(std::string_view text, std::string_view who);

// Regularises one component's covariance (or variances) of occupancy
// `occupancy` frames as `regularization` says. Returns how many entries (or
// eigenvalues) the floor raised.
int regularize_covariance(Eigen::MatrixXd& covariance, const Eigen::VectorXd& global_variance,
                          const CovarianceRegularization& regularization, double occupancy = 0.0);
int regularize_variances(Eigen::Ref<Eigen::VectorXd> variances, const Eigen::VectorXd& global_variance,
                         const CovarianceRegularization& regularization);

// A pivot L_ii² below this fraction of U_ii counts as a failed factorisation.
inline constexpr double kMinRelativePivot = 1e-10;

// The one Cholesky factorisation of covariances and other SPD matrices
// (U = L Lᵀ) that every caller uses: sound when Eigen's LLT succeeds and
// every pivot L_ii² is finite and above kMinRelativePivot · U_ii.
// try_cholesky gives nothing when it is not; cholesky throws avmap::Error
// naming `what` ("…: not positive definite").
std::optional<Eigen::LLT<Eigen::MatrixXd>> try_cholesky(const Eigen::MatrixXd& spd);
Eigen::LLT<Eigen::MatrixXd> cholesky(const Eigen::MatrixXd& spd, std::string_view what);

struct CovarianceFactor {
  Eigen::MatrixXd lower;  // L with U = L Lᵀ
  double jitter = 0.0;    // ε added to U's diagonal to make it factor (0: none)
};

// Cholesky factor of a symmetric covariance. When the factorisation fails or
// is numerically singular, ε·I is added, ε = 1e-10·mean(diag U) growing ×10
// per retry, and the repaired U is written back so that model and factor
// agree. Throws avmap::Error on non-finite input.
CovarianceFactor factor_covariance(Eigen::MatrixXd& covariance);

// The diagonal twin: variances at or below kMinRelativePivot·mean(v) (or
// not positive) are raised to that level. Returns how many were raised.
int repair_variances(Eigen::Ref<Eigen::VectorXd> variances);

}  // namespace avmap::kernels
