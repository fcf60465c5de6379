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
    case DensityForm::mixed: return "mixed";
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
  build(model, lower, form, kernels::Precision::double_precision);
}

Emissions::Emissions(const GmmHmm& model, std::span<const Eigen::MatrixXd> lower, DensityForm form, kernels::Precision precision) {
  build(model, lower, form, precision);
}

void Emissions::build(const GmmHmm& model, std::span<const Eigen::MatrixXd> lower, DensityForm form, kernels::Precision precision) {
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
    kernels::NaturalGaussians natural(model.means, lower, precision);
    if (form == DensityForm::natural || natural.max_precision_trace() <= kNaturalFormMaxPrecisionTrace) {
      cache_.emplace<kernels::NaturalGaussians>(std::move(natural));
      form_ = DensityForm::natural;
      natural_components_ = model.components();
      return;
    }
    // Per component: the natural form where its precision is well scaled, if enough are.
    std::vector<Eigen::Index> good, bad;
    for (int k = 0; k < model.components(); ++k)
      (natural.precision_traces()[std::size_t(k)] <= kNaturalFormMaxPrecisionTrace ? good : bad).push_back(k);
    if (int(good.size()) >= kNaturalFormMinComponents && form == DensityForm::automatic) {
      const auto subset = [&](const std::vector<Eigen::Index>& columns) {
        Eigen::MatrixXd means(model.dim, Eigen::Index(columns.size()));
        std::vector<Eigen::MatrixXd> factors;
        for (std::size_t i = 0; i < columns.size(); ++i) {
          means.col(Eigen::Index(i)) = model.means.col(columns[i]);
          factors.push_back(lower[std::size_t(columns[i])]);
        }
        return std::pair{means, factors};
      };
      const auto [good_means, good_factors] = subset(good);
      kernels::NaturalGaussians well_scaled(good_means, good_factors, precision);
      // The subset's own change of variables: checked again.
      if (well_scaled.max_precision_trace() <= kNaturalFormMaxPrecisionTrace) {
        const auto [bad_means, bad_factors] = subset(bad);
        cache_.emplace<Mixed>(Mixed{std::move(well_scaled), kernels::CholeskyGaussians(bad_means, bad_factors), good, bad});
        form_ = DensityForm::mixed;
        natural_components_ = int(good.size());
        return;
      }
    }
  }
  cache_.emplace<kernels::CholeskyGaussians>(model.means, lower);
  form_ = DensityForm::cholesky;
}

// Each kernel writes its components into the mixed part, from where they go to their columns.
void Emissions::Mixed::log_densities(ConstRowMatrixRef frames, RowMatrixRef out, EmissionScratch& scratch) const {
  const Eigen::Index t = frames.rows();
  const auto scatter = [&](const auto& kernel, const std::vector<Eigen::Index>& columns) {
    RowMap part(scratch.mixed_part.reserve(std::size_t(t) * columns.size()), t, Eigen::Index(columns.size()));
    kernel.log_densities(frames, part, scratch.gaussian);
    for (Eigen::Index r = 0; r < t; ++r) {
      const double* from = part.row(r).data();
      double* to = out.row(r).data();
      for (std::size_t i = 0; i < columns.size(); ++i) to[columns[i]] = from[i];
    }
  };
  scatter(natural, natural_columns);
  scatter(cholesky, cholesky_columns);
}

void Emissions::log_densities(ConstRowMatrixRef frames, RowMatrixRef out, EmissionScratch& scratch) const {
  if (frames.cols() != dim_) fail("Emissions: frames have {} dimensions, the model {}", frames.cols(), dim_);
  if (out.rows() != frames.rows() || out.cols() != log_weights_.size())
    fail("Emissions: the output is {}×{}, expected {}×{} (frames × components)", out.rows(), out.cols(), frames.rows(), log_weights_.size());
  std::visit(
      [&](const auto& cache) {
        using Kernel = std::decay_t<decltype(cache)>;
        if constexpr (std::is_same_v<Kernel, Mixed>) cache.log_densities(frames, out, scratch);
        else if constexpr (!std::is_same_v<Kernel, std::monostate>) cache.log_densities(frames, out, scratch.gaussian);
      },
      cache_);
}

void Emissions::log_joint(ConstRowMatrixRef frames, RowMatrixRef out, EmissionScratch& scratch) const {
  log_densities(frames, out, scratch);
  out.rowwise() += log_weights_;
}

}  // namespace avmap::hmm
