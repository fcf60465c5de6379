// Batched Gaussian log-densities of a block of frames for all components of
// all states at once, as matrix products over cached factors (SPEC §1.1, §5).
//
// Every cache takes the component means as the columns of a d×K matrix and
// writes out(t, k) = log N(x_t; μ_k, U_k) for the rows x_t of a T×d frame
// matrix into a T×K row-major matrix. A cache is built once per M-step.
//
// Internally frames are shifted and scaled by a reference point taken from
// the model itself (centre = mean of the means, scale = per-dimension
// spread of the mixture), x' = (x − c)/s, which keeps the products well
// conditioned whatever the units of the features. The densities returned
// are those of x, not x'.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <Eigen/Core>

#include <span>
#include <string_view>
#include <vector>

namespace avmap::kernels {

// Reference point for the internal change of variables x' = (x − c)/s.
struct FrameScaling {
  Eigen::VectorXd center;  // c, d
  Eigen::VectorXd scale;   // s, d, all > 0
};

// c = mean of the K means; s_i = sqrt(mean_k U_k,ii + variance of μ_k,i),
// the per-dimension standard deviation of the equal-weight mixture.
FrameScaling mixture_scaling(const Eigen::MatrixXd& means, const Eigen::MatrixXd& variances);

// Full covariances in the Cholesky form (the reference path):
//   log N(x) = −½ (d log 2π + log|U| + ‖R (x − μ)‖²),  U = L Lᵀ, R = L⁻¹,
// with the R of all K components stacked so that (X − 1cᵀ) [R_1ᵀ … R_Kᵀ] is
// one GEMM; costs 2·T·K·d² flops.
class CholeskyGaussians {
 public:
  // lower[k] is the lower Cholesky factor L_k of U_k (d×d, positive diagonal).
  CholeskyGaussians(const Eigen::MatrixXd& means, std::span<const Eigen::MatrixXd> lower);

  void log_densities(ConstRowMatrixRef frames, RowMatrixRef out, GaussianScratch& scratch) const;

  int dim() const noexcept { return dim_; }
  int count() const noexcept { return count_; }

 private:
  int dim_ = 0;
  int count_ = 0;
  Eigen::VectorXd center_;
  Eigen::MatrixXd stacked_;     // d × (K·d): block k is R_kᵀ
  Eigen::RowVectorXd offsets_;  // K·d: block k is (R_k (μ_k − c))ᵀ
  Eigen::RowVectorXd log_norm_; // K: −½ (d log 2π + log|U_k|)
};

// Full covariances in the natural-parameter form (Kaldi's full-GMM form):
//   log N(x') = g − ½ x'ᵀ P' x' + x'ᵀ P' μ',  g = −½ (d log 2π + log|U'| + μ'ᵀ P' μ'),
// evaluated as [1, x', vech(x' x'ᵀ)] · W, one GEMM of T × (1 + d + d(d+1)/2)
// by (1 + d + d(d+1)/2) × K: half the flops of the Cholesky form. The product
// is kernels::multiply_packed over weights packed at construction, in double
// or in float (single precision).
// The arithmetic of the natural form's features and GEMM: double, or single
// (float features, weights and product, about twice the rate; each chunk's
// float sums are added in double and the log-densities returned in double).
// The weights are always computed in double.
enum class Precision { double_precision, single_precision };
std::string_view to_string(Precision precision) noexcept;
Precision parse_precision(std::string_view text, std::string_view who);

class NaturalGaussians {
 public:
  NaturalGaussians(const Eigen::MatrixXd& means, std::span<const Eigen::MatrixXd> lower,
                   Precision precision = Precision::double_precision);

  void log_densities(ConstRowMatrixRef frames, RowMatrixRef out, GaussianScratch& scratch) const;

  int dim() const noexcept { return dim_; }
  int count() const noexcept { return count_; }
  Precision precision() const noexcept { return precision_; }
  // max_k trace(P'_k): how far from unit scale the precisions are after the
  // change of variables; large values cost accuracy (cancellation).
  double max_precision_trace() const noexcept { return max_precision_trace_; }
  // trace(P'_k) of each component.
  const std::vector<double>& precision_traces() const noexcept { return precision_traces_; }
  static int feature_count(int dim) noexcept { return 1 + dim + dim * (dim + 1) / 2; }

 private:
  int dim_ = 0;
  int count_ = 0;
  Eigen::VectorXd center_;
  Eigen::VectorXd inverse_scale_;
  // (1 + d + d(d+1)/2) × K, row-major.
  RowMatrix weights_;
  // The features of rows [first_row, last_row) of the upper triangle, at
  // `offset` in weights_ (the first chunk also holds 1 and x'); its rows of
  // the weights packed for kernels::multiply_packed at `packed` in packed_.
  struct FeatureChunk {
    Eigen::Index first_row, last_row, offset, features;
    std::size_t packed = 0;
  };
  std::vector<double> packed_;         // double precision: the weights a chunk at a time, packed once
  std::vector<float> packed_single_;   // single precision: the same in float
  std::vector<FeatureChunk> chunks_;
  Eigen::Index chunk_features_ = 0;
  Precision precision_ = Precision::double_precision;
  template <class Scalar>
  void evaluate(ConstRowMatrixRef frames, RowMatrixRef out, GaussianScratch& scratch) const;
  double max_precision_trace_ = 0.0;
  std::vector<double> precision_traces_;
};

// Diagonal covariances: log N(x) = −½ Σ_i (log 2π σ²_i + (x_i − μ_i)²/σ²_i),
// as one GEMM of [1, x', x'²] (T × (2d+1)) by (2d+1) × K.
class DiagonalGaussians {
 public:
  // variances: d×K, all > 0.
  DiagonalGaussians(const Eigen::MatrixXd& means, const Eigen::MatrixXd& variances);

  void log_densities(ConstRowMatrixRef frames, RowMatrixRef out, GaussianScratch& scratch) const;

  int dim() const noexcept { return dim_; }
  int count() const noexcept { return count_; }

 private:
  int dim_ = 0;
  int count_ = 0;
  Eigen::VectorXd center_;
  Eigen::VectorXd inverse_scale_;
  std::vector<double> packed_;  // the (2d + 1) × K weights, packed for kernels::multiply_packed
};

// −½ (d log 2π + log|U|), the log-density's constant, from U's lower Cholesky factor L (d×d).
double log_normalizer(const Eigen::MatrixXd& lower);

namespace reference {
// log N(x; μ, U) for one frame and one full covariance, by an LLT solve.
double gaussian_log_density(const Eigen::VectorXd& x, const Eigen::VectorXd& mean,
                            const Eigen::MatrixXd& covariance);
}  // namespace reference

}  // namespace avmap::kernels
