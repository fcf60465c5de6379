// Covariance regularization and a Cholesky factorisation that recovers
// from (numerically) singular covariances.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <optional>
#include <string_view>

namespace avmap::kernels {

struct CovarianceRegularization {
  // HTK's vFloor (HTK Book §8.2): each diagonal entry is floored at
  // relative_floor × the global variance of its dimension.
  double relative_floor = 1e-3;
  // An absolute amount added to every diagonal entry, as hmmlearn's
  // min_covar (default 1e-3 there) and the MATLAB HMM toolbox's cov_prior
  // (0.01 there). 0 here by default.
  double diagonal_prior = 0.0;
};

// U_ii ← max(U_ii, relative_floor · g_i) + diagonal_prior, g = global variance.
// Returns how many diagonal entries were raised by the floor.
int regularize_covariance(Eigen::MatrixXd& covariance, const Eigen::VectorXd& global_variance,
                          const CovarianceRegularization& regularization);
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
