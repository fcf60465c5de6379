#include "avmap/kernels/gaussian.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"
#include "avmap/kernels/simd.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <type_traits>

namespace avmap::kernels {
namespace {
// Checked in every build: a wrongly sized output would be written out of bounds.
void check_shapes(const char* who, ConstRowMatrixRef frames, RowMatrixRef out, Eigen::Index dim, Eigen::Index count) {
  if (frames.cols() != dim) fail("{}: frames have {} dimensions, the Gaussians {}", who, frames.cols(), dim);
  if (out.rows() != frames.rows() || out.cols() != count)
    fail("{}: the output is {}×{}, expected {}×{} (frames × components)", who, out.rows(), out.cols(), frames.rows(), count);
}
}  // namespace
namespace {

constexpr double kLog2Pi = 1.8378770664093454835606594728112;  // log 2π
// Frames per block: the natural-form feature block (B × d(d+1)/2) and the
// Cholesky-form product block stay within the last-level cache.
constexpr Eigen::Index kFrameBlock = 128;
// Columns of the stacked Cholesky product per pass (component groups).
constexpr Eigen::Index kCholeskyColumns = 1024;
// The natural form's frames per block and features per chunk: a chunk of
// the feature block (256 × 256 doubles, 512 KiB) is built and multiplied
// while it is in cache, instead of building the whole T × d(d+1)/2 block
// (12 MiB at d = 154) first (bench_kernels, d = 154, K = 48: 0.57 → 0.86 of
// GEMM; 128/512/1024 and 192/512 measured no better).
constexpr Eigen::Index kNaturalFrameBlock = 256;
constexpr Eigen::Index kNaturalChunkFeatures = 256;

void check_factors(const char* who, const Eigen::MatrixXd& means, std::span<const Eigen::MatrixXd> lower) {
  if (means.cols() != static_cast<Eigen::Index>(lower.size()))
    fail("{}: {} means but {} covariance factors", who, means.cols(), lower.size());
  for (std::size_t k = 0; k < lower.size(); ++k) {
    if (lower[k].rows() != means.rows() || lower[k].cols() != means.rows())
      fail("{}: factor {} is {}×{}, expected {}×{}", who, k, lower[k].rows(), lower[k].cols(), means.rows(),
           means.rows());
    if (!(lower[k].diagonal().array() > 0.0).all())
      fail("{}: factor {} has a non-positive diagonal", who, k);
  }
}

Eigen::MatrixXd factor_variances(std::span<const Eigen::MatrixXd> lower, Eigen::Index dim) {
  Eigen::MatrixXd variances(dim, static_cast<Eigen::Index>(lower.size()));
  for (std::size_t k = 0; k < lower.size(); ++k)
    variances.col(static_cast<Eigen::Index>(k)) = lower[k].rowwise().squaredNorm();  // diag(L Lᵀ)
  return variances;
}

// Writes the scaled frames x' = (x − c) ∘ s⁻¹ of one block into `scaled`.
void scale_block(ConstRowMatrixRef frames, Eigen::Index begin, Eigen::Index rows, const Eigen::VectorXd& center,
                 const Eigen::VectorXd& inverse_scale, RowMap& scaled) {
  scaled.noalias() = ((frames.middleRows(begin, rows).rowwise() - center.transpose()).array().rowwise() *
                     inverse_scale.transpose().array())
                        .matrix();
}

}  // namespace

FrameScaling mixture_scaling(const Eigen::MatrixXd& means, const Eigen::MatrixXd& variances) {
  FrameScaling scaling;
  const Eigen::Index k = means.cols();
  scaling.center = means.rowwise().mean();
  const Eigen::VectorXd spread =
      variances.rowwise().mean() + (means.colwise() - scaling.center).rowwise().squaredNorm() / double(k);
  scaling.scale = spread.unaryExpr([](double v) { return std::isfinite(v) && v > 0.0 ? std::sqrt(v) : 1.0; });
  return scaling;
}

// ---------------------------------------------------------------------------
double log_normalizer(const Eigen::MatrixXd& lower) {
  return -0.5 * (double(lower.rows()) * kLog2Pi + 2.0 * lower.diagonal().array().log().sum());
}

CholeskyGaussians::CholeskyGaussians(const Eigen::MatrixXd& means, std::span<const Eigen::MatrixXd> lower) {
  check_factors("CholeskyGaussians", means, lower);
  dim_ = static_cast<int>(means.rows());
  count_ = static_cast<int>(means.cols());
  const Eigen::Index d = dim_;
  center_ = means.rowwise().mean();
  stacked_.resize(d, d * count_);
  offsets_.resize(d * count_);
  log_norm_.resize(count_);
  for (Eigen::Index k = 0; k < count_; ++k) {
    const auto& l = lower[static_cast<std::size_t>(k)];
    const Eigen::MatrixXd r = l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(d, d));
    stacked_.middleCols(k * d, d) = r.transpose();
    offsets_.segment(k * d, d) = (r * (means.col(k) - center_)).transpose();
    log_norm_(k) = log_normalizer(l);
  }
}

void CholeskyGaussians::log_densities(ConstRowMatrixRef frames, RowMatrixRef out, GaussianScratch& scratch) const {
  check_shapes("CholeskyGaussians::log_densities", frames, out, dim_, count_);
  const Eigen::Index d = dim_;
  const Eigen::Index group = std::max<Eigen::Index>(1, kCholeskyColumns / d);
  const Eigen::Index t_total = frames.rows();
  double* centered_memory = scratch.centred.reserve(std::size_t(kFrameBlock * d));
  double* product_memory = scratch.products.reserve(std::size_t(kFrameBlock * (group * d + 1)));
  for (Eigen::Index t0 = 0; t0 < t_total; t0 += kFrameBlock) {
    const Eigen::Index rows = std::min(kFrameBlock, t_total - t0);
    RowMap centered(centered_memory, rows, d);
    centered.noalias() = frames.middleRows(t0, rows).rowwise() - center_.transpose();
    for (Eigen::Index k0 = 0; k0 < count_; k0 += group) {
      const Eigen::Index ks = std::min(group, Eigen::Index(count_) - k0);
      // Column-major, so that each coordinate of each component is a
      // contiguous column over frames and the squared norms vectorise.
      Eigen::Map<Eigen::MatrixXd> product(product_memory, rows, ks * d);
      Eigen::Map<Eigen::ArrayXd> norm(product_memory + rows * ks * d, rows);
      product.noalias() = centered * stacked_.middleCols(k0 * d, ks * d);
      for (Eigen::Index k = 0; k < ks; ++k) {
        norm.setZero();
        for (Eigen::Index i = 0; i < d; ++i)
          norm += (product.col(k * d + i).array() - offsets_((k0 + k) * d + i)).square();
        out.col(k0 + k).segment(t0, rows) = (log_norm_(k0 + k) - 0.5 * norm).matrix();
      }
    }
  }
}

// ---------------------------------------------------------------------------
std::string_view to_string(Precision precision) noexcept {
  return precision == Precision::single_precision ? "single" : "double";
}

Precision parse_precision(std::string_view text, std::string_view who) {
  if (text == "double") return Precision::double_precision;
  if (text == "single") return Precision::single_precision;
  fail("{}: unknown precision '{}' (expected double or single)", who, text);
}

NaturalGaussians::NaturalGaussians(const Eigen::MatrixXd& means, std::span<const Eigen::MatrixXd> lower, Precision precision)
    : precision_(precision) {
  check_factors("NaturalGaussians", means, lower);
  dim_ = static_cast<int>(means.rows());
  count_ = static_cast<int>(means.cols());
  const Eigen::Index d = dim_;
  const FrameScaling scaling = mixture_scaling(means, factor_variances(lower, d));
  center_ = scaling.center;
  inverse_scale_ = scaling.scale.cwiseInverse();
  const double log_jacobian = scaling.scale.array().log().sum();
  weights_.resize(feature_count(dim_), count_);
  for (Eigen::Index k = 0; k < count_; ++k) {
    // Scaled factor L' = S⁻¹ L, so U' = S⁻¹ U S⁻¹; R' = L'⁻¹, P' = R'ᵀ R'.
    const Eigen::MatrixXd l = inverse_scale_.asDiagonal() * lower[static_cast<std::size_t>(k)];
    const Eigen::MatrixXd r = l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(d, d));
    const Eigen::MatrixXd precision = r.transpose() * r;
    const Eigen::VectorXd mean = (means.col(k) - center_).cwiseProduct(inverse_scale_);
    const Eigen::VectorXd whitened = r * mean;
    max_precision_trace_ = std::max(max_precision_trace_, precision.trace());
    precision_traces_.push_back(precision.trace());
    auto w = weights_.col(k);
    w(0) = -0.5 * (double(d) * kLog2Pi + 2.0 * l.diagonal().array().log().sum() + whitened.squaredNorm()) -
           log_jacobian;
    w.segment(1, d) = r.transpose() * whitened;  // P' μ'
    Eigen::Index o = 1 + d;
    for (Eigen::Index i = 0; i < d; ++i) {
      w(o++) = -0.5 * precision(i, i);
      for (Eigen::Index j = i + 1; j < d; ++j) w(o++) = -precision(i, j);
    }
  }
  // Rows of the quadratic features grouped into chunks of about
  // kNaturalChunkFeatures (the first also holds the constant and linear ones).
  const Eigen::Index target = kNaturalChunkFeatures;
  Eigen::Index offset = 0, row = 0;
  while (row < d) {
    FeatureChunk chunk{row, row, offset, row == 0 ? 1 + d : 0};
    while (chunk.last_row < d && (chunk.last_row == chunk.first_row || chunk.features + (d - chunk.last_row) <= target)) {
      chunk.features += d - chunk.last_row;
      ++chunk.last_row;
    }
    offset += chunk.features;
    row = chunk.last_row;
    chunk_features_ = std::max(chunk_features_, chunk.features);
    chunks_.push_back(chunk);
  }
  // The weights a chunk at a time, packed once: in double, or rounded to float for single precision.
  const bool single = precision_ == Precision::single_precision;
  std::size_t size = 0;
  for (FeatureChunk& chunk : chunks_) {
    chunk.packed = size;
    size += single ? packed_size<float>(std::size_t(chunk.features), std::size_t(count_))
                   : packed_size<double>(std::size_t(chunk.features), std::size_t(count_));
  }
  if (single) {
    const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rounded = weights_.cast<float>();
    packed_single_.resize(size);
    for (const FeatureChunk& chunk : chunks_)
      pack_panels(rounded.row(chunk.offset).data(), std::size_t(count_), std::size_t(chunk.features), std::size_t(count_),
                  packed_single_.data() + chunk.packed);
    return;
  }
  packed_.resize(size);
  for (const FeatureChunk& chunk : chunks_)
    pack_panels(weights_.row(chunk.offset).data(), std::size_t(count_), std::size_t(chunk.features), std::size_t(count_),
                packed_.data() + chunk.packed);
}

void NaturalGaussians::log_densities(ConstRowMatrixRef frames, RowMatrixRef out, GaussianScratch& scratch) const {
  check_shapes("NaturalGaussians::log_densities", frames, out, dim_, count_);
  if (precision_ == Precision::single_precision) evaluate<float>(frames, out, scratch);
  else evaluate<double>(frames, out, scratch);
}

// Scalar: the features' and the product's arithmetic. Single precision builds φ(x') from x' rounded to float,
// multiplies each chunk in float (kernels::multiply_packed over float panels) and adds the chunks' results in
// double, so that the rounding of a log-density is that of one chunk's float sum, not of all of them.
template <class Scalar>
void NaturalGaussians::evaluate(ConstRowMatrixRef frames, RowMatrixRef out, GaussianScratch& scratch) const {
  constexpr bool single = std::is_same_v<Scalar, float>;
  const Eigen::Index d = dim_;
  const Eigen::Index t_total = frames.rows();
  const Eigen::Index block = kNaturalFrameBlock;
  double* scaled_memory = scratch.scaled.reserve(std::size_t(block * d));
  Scalar* feature_memory = nullptr;
  float* result_memory = nullptr;  // single: a chunk's float results, added into `out`
  float* rounded_memory = nullptr; // single: x' in float
  if constexpr (single) {
    feature_memory = scratch.single_features.reserve(std::size_t(block * (chunk_features_ + d)));
    rounded_memory = feature_memory + block * chunk_features_;
    result_memory = scratch.single_results.reserve(std::size_t(block * count_));
  } else {
    feature_memory = scratch.features.reserve(std::size_t(block * chunk_features_));
  }
  for (Eigen::Index t0 = 0; t0 < t_total; t0 += block) {
    const Eigen::Index rows = std::min(block, t_total - t0);
    RowMap scaled(scaled_memory, rows, d);
    scale_block(frames, t0, rows, center_, inverse_scale_, scaled);
    const Scalar* frame_rows = nullptr;
    if constexpr (single) {
      for (Eigen::Index i = 0; i < rows * d; ++i) rounded_memory[i] = float(scaled_memory[i]);
      frame_rows = rounded_memory;
    } else {
      frame_rows = scaled_memory;
    }
    auto result = out.middleRows(t0, rows);
    // φ(x') = [1, x', x'_i x'_j for i ≤ j] in the order of weights_, built a
    // chunk of rows i at a time so that the chunk stays in cache for its product.
    for (std::size_t c = 0; c < chunks_.size(); ++c) {
      const FeatureChunk& chunk = chunks_[c];
      upper_products(frame_rows, std::size_t(d), std::size_t(rows), std::size_t(d), std::size_t(chunk.first_row),
                     std::size_t(chunk.last_row), c == 0, feature_memory, std::size_t(chunk.features));
      if constexpr (single) {
        multiply_packed(feature_memory, std::size_t(chunk.features), std::size_t(rows), std::size_t(chunk.features),
                        packed_single_.data() + chunk.packed, std::size_t(count_), result_memory, std::size_t(count_), false);
        const Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> part(result_memory, rows,
                                                                                                           count_);
        if (c == 0) result = part.cast<double>();
        else result += part.cast<double>();
      } else {
        multiply_packed(feature_memory, std::size_t(chunk.features), std::size_t(rows), std::size_t(chunk.features),
                        packed_.data() + chunk.packed, std::size_t(count_), result.data(), std::size_t(result.outerStride()),
                        c > 0);
      }
    }
  }
}

// ---------------------------------------------------------------------------
DiagonalGaussians::DiagonalGaussians(const Eigen::MatrixXd& means, const Eigen::MatrixXd& variances) {
  if (means.rows() != variances.rows() || means.cols() != variances.cols())
    fail("DiagonalGaussians: means are {}×{} but variances {}×{}", means.rows(), means.cols(), variances.rows(),
         variances.cols());
  if (!(variances.array() > 0.0).all()) fail("DiagonalGaussians: a variance is not positive");
  dim_ = static_cast<int>(means.rows());
  count_ = static_cast<int>(means.cols());
  const Eigen::Index d = dim_;
  const FrameScaling scaling = mixture_scaling(means, variances);
  center_ = scaling.center;
  inverse_scale_ = scaling.scale.cwiseInverse();
  const double log_jacobian = scaling.scale.array().log().sum();
  RowMatrix weights(2 * d + 1, count_);
  for (Eigen::Index k = 0; k < count_; ++k) {
    const Eigen::ArrayXd var = variances.col(k).array() * inverse_scale_.array().square();
    const Eigen::ArrayXd mean = (means.col(k) - center_).array() * inverse_scale_.array();
    const Eigen::ArrayXd precision = var.inverse();
    weights(0, k) = -0.5 * ((kLog2Pi + var.log()).sum() + (mean.square() * precision).sum()) - log_jacobian;
    weights.col(k).segment(1, d) = (mean * precision).matrix();
    weights.col(k).segment(1 + d, d) = (-0.5 * precision).matrix();
  }
  packed_.resize(packed_size(std::size_t(2 * d + 1), std::size_t(count_)));
  pack_panels(weights.data(), std::size_t(count_), std::size_t(2 * d + 1), std::size_t(count_), packed_.data());
}

void DiagonalGaussians::log_densities(ConstRowMatrixRef frames, RowMatrixRef out, GaussianScratch& scratch) const {
  check_shapes("DiagonalGaussians::log_densities", frames, out, dim_, count_);
  const Eigen::Index d = dim_;
  const Eigen::Index t_total = frames.rows();
  double* feature_memory = scratch.features.reserve(std::size_t(kFrameBlock * (2 * d + 1)));
  double* scaled_memory = scratch.scaled.reserve(std::size_t(kFrameBlock * d));
  for (Eigen::Index t0 = 0; t0 < t_total; t0 += kFrameBlock) {
    const Eigen::Index rows = std::min(kFrameBlock, t_total - t0);
    RowMap scaled(scaled_memory, rows, d);
    scale_block(frames, t0, rows, center_, inverse_scale_, scaled);
    RowMap phi(feature_memory, rows, 2 * d + 1);
    phi.col(0).setOnes();
    phi.middleCols(1, d) = scaled;
    phi.middleCols(1 + d, d) = scaled.array().square().matrix();
    multiply_packed(phi.data(), std::size_t(2 * d + 1), std::size_t(rows), std::size_t(2 * d + 1), packed_.data(),
                    std::size_t(count_), out.row(t0).data(), std::size_t(out.outerStride()), false);
  }
}

namespace reference {
double gaussian_log_density(const Eigen::VectorXd& x, const Eigen::VectorXd& mean,
                            const Eigen::MatrixXd& covariance) {
  const Eigen::LLT<Eigen::MatrixXd> llt = cholesky(covariance, "gaussian_log_density: covariance");
  const Eigen::VectorXd z = llt.matrixL().solve(x - mean);
  const double log_det = 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  return -0.5 * (double(x.size()) * kLog2Pi + log_det + z.squaredNorm());
}
}  // namespace reference

}  // namespace avmap::kernels
