#include "avmap/hmm/emissions.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"

#include <Eigen/Cholesky>

namespace avmap::hmm {

std::string_view to_string(DensityForm form) noexcept {
  switch (form) {
    case DensityForm::automatic: return "auto";
    case DensityForm::cholesky: return "cholesky";
    case DensityForm::natural: return "natural";
  }
  return "auto";
}

DensityForm parse_density_form(std::string_view text, std::string_view who) {
  if (text == "auto" || text == "automatic") return DensityForm::automatic;
  if (text == "cholesky") return DensityForm::cholesky;
  if (text == "natural") return DensityForm::natural;
  fail("{}: unknown density form '{}' (expected auto, cholesky or natural)", who, text);
}

Emissions::Emissions(const GmmHmm& model, DensityForm form, std::string_view who) {
  std::vector<Eigen::MatrixXd> lower;
  if (model.covariance == CovarianceType::full) {
    lower.reserve(model.covariances.size());
    for (std::size_t k = 0; k < model.covariances.size(); ++k) {
      lower.emplace_back(kernels::cholesky(model.covariances[k], fmt::format("{}: covariance of component {}", who, k)).matrixL());
    }
  }
  build(model, lower, form);
}

Emissions::Emissions(const GmmHmm& model, std::span<const Eigen::MatrixXd> lower, DensityForm form) {
  build(model, lower, form);
}

void Emissions::build(const GmmHmm& model, std::span<const Eigen::MatrixXd> lower, DensityForm form) {
  dim_ = model.dim;
  log_weights_.resize(model.components());
  for (int j = 0; j < model.states; ++j)
    for (int m = 0; m < model.mixtures; ++m) log_weights_(j * model.mixtures + m) = model.log_weights(j, m);
  if (model.covariance == CovarianceType::diagonal) {
    cache_.emplace<kernels::DiagonalGaussians>(model.means, model.variances);
    form_ = DensityForm::cholesky;
    return;
  }
  const bool natural_pays = model.components() >= kNaturalFormMinComponents;
  if (form == DensityForm::natural || (form == DensityForm::automatic && natural_pays)) {
    kernels::NaturalGaussians natural(model.means, lower);
    if (form == DensityForm::natural || natural.max_precision_trace() <= kNaturalFormMaxPrecisionTrace) {
      cache_.emplace<kernels::NaturalGaussians>(std::move(natural));
      form_ = DensityForm::natural;
      return;
    }
  }
  cache_.emplace<kernels::CholeskyGaussians>(model.means, lower);
  form_ = DensityForm::cholesky;
}

void Emissions::log_densities(ConstRowMatrixRef frames, RowMatrixRef out, Workspace& workspace) const {
  if (frames.cols() != dim_) fail("Emissions: frames have {} dimensions, the model {}", frames.cols(), dim_);
  if (out.rows() != frames.rows() || out.cols() != log_weights_.size())
    fail("Emissions: the output is {}×{}, expected {}×{} (frames × components)", out.rows(), out.cols(), frames.rows(), log_weights_.size());
  std::visit(
      [&](const auto& cache) {
        if constexpr (!std::is_same_v<std::decay_t<decltype(cache)>, std::monostate>)
          cache.log_densities(frames, out, workspace);
      },
      cache_);
}

void Emissions::log_joint(ConstRowMatrixRef frames, RowMatrixRef out, Workspace& workspace) const {
  log_densities(frames, out, workspace);
  out.rowwise() += log_weights_;
}

}  // namespace avmap::hmm
