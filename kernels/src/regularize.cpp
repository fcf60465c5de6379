#include "avmap/kernels/regularize.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>

namespace avmap::kernels {

int regularize_covariance(Eigen::MatrixXd& covariance, const Eigen::VectorXd& global_variance,
                          const CovarianceRegularization& regularization) {
  int floored = 0;
  for (Eigen::Index i = 0; i < covariance.rows(); ++i) {
    const double floor = regularization.relative_floor * global_variance(i);
    if (covariance(i, i) < floor) {
      covariance(i, i) = floor;
      ++floored;
    }
    covariance(i, i) += regularization.diagonal_prior;
  }
  return floored;
}

int regularize_variances(Eigen::Ref<Eigen::VectorXd> variances, const Eigen::VectorXd& global_variance,
                         const CovarianceRegularization& regularization) {
  int floored = 0;
  for (Eigen::Index i = 0; i < variances.size(); ++i) {
    const double floor = regularization.relative_floor * global_variance(i);
    if (variances(i) < floor) {
      variances(i) = floor;
      ++floored;
    }
    variances(i) += regularization.diagonal_prior;
  }
  return floored;
}

std::optional<Eigen::LLT<Eigen::MatrixXd>> try_cholesky(const Eigen::MatrixXd& spd) {
  if (spd.rows() != spd.cols() || !spd.allFinite()) return std::nullopt;
  Eigen::LLT<Eigen::MatrixXd> llt(spd);
  if (llt.info() != Eigen::Success) return std::nullopt;
  const Eigen::MatrixXd& l = llt.matrixLLT();
  for (Eigen::Index i = 0; i < l.rows(); ++i) {
    const double pivot = l(i, i) * l(i, i);
    if (!(pivot > kMinRelativePivot * spd(i, i)) || !std::isfinite(pivot)) return std::nullopt;
  }
  return llt;
}

Eigen::LLT<Eigen::MatrixXd> cholesky(const Eigen::MatrixXd& spd, std::string_view what) {
  auto llt = try_cholesky(spd);
  if (!llt) fail("{}: not positive definite", what);
  return std::move(*llt);
}

CovarianceFactor factor_covariance(Eigen::MatrixXd& covariance) {
  if (!covariance.allFinite()) fail("factor_covariance: covariance has a non-finite entry");
  const double mean_diagonal = covariance.diagonal().cwiseAbs().mean();
  const double base = mean_diagonal > 0.0 ? mean_diagonal : 1.0;
  CovarianceFactor result;
  for (int attempt = 0; attempt < 40; ++attempt) {
    const double jitter = attempt == 0 ? 0.0 : base * 1e-10 * std::pow(10.0, attempt - 1);
    Eigen::MatrixXd trial = covariance;
    trial.diagonal().array() += jitter;
    if (auto llt = try_cholesky(trial)) {
      covariance = trial;
      result.lower = llt->matrixL();
      result.jitter = jitter;
      return result;
    }
  }
  fail("factor_covariance: covariance could not be made positive definite");
}

int repair_variances(Eigen::Ref<Eigen::VectorXd> variances) {
  if (!variances.allFinite()) fail("repair_variances: a variance is not finite");
  const double mean = variances.cwiseAbs().mean();
  const double floor = kMinRelativePivot * (mean > 0.0 ? mean : 1.0);
  int repaired = 0;
  for (Eigen::Index i = 0; i < variances.size(); ++i) {
    if (!(variances(i) > floor)) {
      variances(i) = floor;
      ++repaired;
    }
  }
  return repaired;
}

}  // namespace avmap::kernels
