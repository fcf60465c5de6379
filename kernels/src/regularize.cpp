#include "avmap/kernels/regularize.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <vector>

namespace avmap::kernels {

std::string_view to_string(RegularizationMethod method) noexcept {
  switch (method) {
    case RegularizationMethod::vfloor: return "vfloor";
    case RegularizationMethod::additive: return "additive";
    case RegularizationMethod::eigen: return "eigen";
    case RegularizationMethod::shrink: return "shrink";
  }
  return "vfloor";
}

RegularizationMethod parse_regularization_method(std::string_view text, std::string_view who) {
  for (auto m : {RegularizationMethod::vfloor, RegularizationMethod::additive, RegularizationMethod::eigen, RegularizationMethod::shrink})
    if (text == to_string(m)) return m;
  fail("{}: unknown covariance regularisation '{}' (expected vfloor, additive, eigen or shrink)", who, text);
}

std::string to_string(const CovarianceRegularization& r) {
  std::string text = fmt::format("{}:{}", to_string(r.method), r.relative_floor);
  if (r.method == RegularizationMethod::shrink) text += fmt::format(":{}", r.shrinkage_frames);
  return text;
}

CovarianceRegularization parse_regularization(std::string_view text, std::string_view who) {
  std::vector<std::string_view> parts;
  for (std::size_t at = 0;;) {
    const std::size_t colon = text.find(':', at);
    parts.push_back(text.substr(at, colon == std::string_view::npos ? std::string_view::npos : colon - at));
    if (colon == std::string_view::npos) break;
    at = colon + 1;
  }
  CovarianceRegularization r;
  r.method = parse_regularization_method(parts[0], who);
  const auto number = [&](std::string_view part, const char* what) {
    double v = 0.0;
    const auto [end, error] = std::from_chars(part.data(), part.data() + part.size(), v);
    if (error != std::errc() || end != part.data() + part.size() || !std::isfinite(v) || v < 0.0)
      fail("{}: '{}': the {} must be a non-negative number, got '{}'", who, text, what, part);
    return v;
  };
  const std::size_t expected = r.method == RegularizationMethod::shrink ? 3 : 2;
  if (parts.size() > expected || (r.method == RegularizationMethod::shrink && parts.size() != 3))
    fail("{}: '{}': expected {}", who, text, r.method == RegularizationMethod::shrink ? "shrink:FLOOR:TAU" : "METHOD[:FLOOR]");
  if (parts.size() >= 2) r.relative_floor = number(parts[1], "floor");
  if (parts.size() == 3) r.shrinkage_frames = number(parts[2], "shrinkage");
  return r;
}

namespace {
int vfloor(Eigen::MatrixXd& u, const Eigen::VectorXd& g, double f) {
  int floored = 0;
  for (Eigen::Index i = 0; i < u.rows(); ++i)
    if (u(i, i) < f * g(i)) {
      u(i, i) = f * g(i);
      ++floored;
    }
  return floored;
}
}  // namespace

int regularize_covariance(Eigen::MatrixXd& covariance, const Eigen::VectorXd& global_variance,
                          const CovarianceRegularization& r, double occupancy) {
  const double f = r.relative_floor;
  int floored = 0;
  switch (r.method) {
    case RegularizationMethod::vfloor:
      floored = vfloor(covariance, global_variance, f);
      break;
    case RegularizationMethod::additive:
      covariance.diagonal() += f * global_variance;
      break;
    case RegularizationMethod::eigen: {
      const double floor = f * global_variance.minCoeff();
      const Eigen::MatrixXd symmetric = 0.5 * (covariance + covariance.transpose());
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(symmetric);
      if (solver.info() != Eigen::Success) fail("regularize_covariance: the eigen-decomposition failed");
      Eigen::VectorXd values = solver.eigenvalues();
      for (Eigen::Index i = 0; i < values.size(); ++i)
        if (values(i) < floor) values(i) = floor, ++floored;
      if (floored > 0) covariance = solver.eigenvectors() * values.asDiagonal() * solver.eigenvectors().transpose();
      break;
    }
    case RegularizationMethod::shrink: {
      const double tau = r.shrinkage_frames, rho = tau > 0.0 ? tau / (std::max(occupancy, 0.0) + tau) : 0.0;
      const Eigen::VectorXd diagonal = covariance.diagonal();
      covariance *= 1.0 - rho;
      covariance.diagonal() = diagonal;
      floored = vfloor(covariance, global_variance, f);
      break;
    }
  }
  covariance.diagonal().array() += r.diagonal_prior;
  return floored;
}

int regularize_variances(Eigen::Ref<Eigen::VectorXd> variances, const Eigen::VectorXd& global_variance,
                         const CovarianceRegularization& r) {
  const double f = r.relative_floor;
  int floored = 0;
  for (Eigen::Index i = 0; i < variances.size(); ++i) {
    const double floor = r.method == RegularizationMethod::eigen ? f * global_variance.minCoeff() : f * global_variance(i);
    if (r.method == RegularizationMethod::additive) variances(i) += floor;
    else if (variances(i) < floor) variances(i) = floor, ++floored;
    variances(i) += r.diagonal_prior;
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
