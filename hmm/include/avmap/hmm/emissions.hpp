// The emission side of a GMM-HMM, cached for evaluation: mixture log-weights
// and one batched Gaussian log-density kernel for all K components.
#pragma once

#include "avmap/hmm/model.hpp"
#include "avmap/kernels/gaussian.hpp"

#include <string_view>
#include <variant>
#include <vector>

namespace avmap::hmm {

// Which full-covariance kernel evaluates the densities. automatic takes the
// natural-parameter form (half the flops) when there are enough components
// for its narrow GEMM to run well, for the components whose precisions are
// close enough to unit scale for it to be accurate, and the Cholesky form for
// the rest (mixed: both kernels, each on its components); the Cholesky form
// for all when too few components qualify.
enum class DensityForm { automatic, cholesky, natural, mixed };
std::string_view to_string(DensityForm form) noexcept;
DensityForm parse_density_form(std::string_view text, std::string_view who);

// In the frame scaling of NaturalGaussians, a max_k trace(P'_k) above this
// makes automatic choose the Cholesky form: the natural form then loses more
// than ~1e-9 relative to cancellation.
inline constexpr double kNaturalFormMaxPrecisionTrace = 1e7;
// Below this many components the natural form's T×K GEMM is too narrow to
// beat the Cholesky form (bench_kernels: at K = 5 it is 2–3× slower for
// d = 14…154, at K = 24 level or faster, at K ≥ 48 up to 1.6× faster).
inline constexpr int kNaturalFormMinComponents = 20;

// What Emissions uses between frames, one per thread.
struct EmissionScratch {
  kernels::GaussianScratch gaussian;  // the density kernels'
  ScratchBuffer<double> mixed_part;   // mixed form: one kernel's components, before they go to their columns
};

class Emissions {
 public:
  // Factors the model's covariances; throws avmap::Error naming `who` if one
  // is not positive definite.
  explicit Emissions(const GmmHmm& model, DensityForm form = DensityForm::automatic,
                     std::string_view who = "Emissions");
  // With the Cholesky factors of the full covariances already at hand
  // (ignored for diagonal models).
  // `precision`: the arithmetic of the natural-form components (the Cholesky
  // and diagonal forms are always double).
  Emissions(const GmmHmm& model, std::span<const Eigen::MatrixXd> lower, DensityForm form,
            kernels::Precision precision = kernels::Precision::double_precision);

  // out(t, k) = log c_k + log N(x_t; μ_k, U_k), out T×K.
  void log_joint(ConstRowMatrixRef frames, RowMatrixRef out, EmissionScratch& scratch) const;
  // out(t, k) = log N(x_t; μ_k, U_k).
  void log_densities(ConstRowMatrixRef frames, RowMatrixRef out, EmissionScratch& scratch) const;

  int dim() const noexcept { return dim_; }
  int components() const noexcept { return static_cast<int>(log_weights_.size()); }
  // The form actually used (never automatic; cholesky for diagonal models).
  DensityForm form() const noexcept { return form_; }
  // Components in the natural form (all for natural, none for cholesky).
  int natural_components() const noexcept { return natural_components_; }

 private:
  void build(const GmmHmm& model, std::span<const Eigen::MatrixXd> lower, DensityForm form, kernels::Precision precision);

  // The natural form for the well-conditioned components, the Cholesky form for the others.
  struct Mixed {
    kernels::NaturalGaussians natural;
    kernels::CholeskyGaussians cholesky;
    std::vector<Eigen::Index> natural_columns, cholesky_columns;
    void log_densities(ConstRowMatrixRef frames, RowMatrixRef out, EmissionScratch& scratch) const;
  };

  int dim_ = 0;
  DensityForm form_ = DensityForm::cholesky;
  int natural_components_ = 0;
  Eigen::RowVectorXd log_weights_;  // K, component-major
  std::variant<std::monostate, kernels::CholeskyGaussians, kernels::NaturalGaussians, kernels::DiagonalGaussians, Mixed> cache_;
};

}  // namespace avmap::hmm
