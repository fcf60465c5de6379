// Array conventions shared by the whole library.
#pragma once

// GCC 12 reports -Wuninitialized inside its own AVX-512 intrinsics (_mm512_undefined_pd, GCC bug 105593,
// fixed in GCC 13) when Eigen's vectorised log is inlined; the intrinsic headers are first included here,
// through Eigen, so the false positive is silenced for them alone and a warning still means ours.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
#endif
#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstddef>
#include <vector>

namespace avmap {

// Frames are rows: a sequence of T frames of dimension d is a T×d row-major
// matrix, so that one frame is contiguous.
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixRef = Eigen::Ref<RowMatrix>;
using ConstRowMatrixRef = Eigen::Ref<const RowMatrix>;
using RowMap = Eigen::Map<RowMatrix>;
using ConstRowMap = Eigen::Map<const RowMatrix>;

// Element-wise exp through std::exp. Eigen's vectorised exp clamps its
// argument, so that exp(−inf) comes out as ~5.6e−309 instead of 0: never use
// it on log-probabilities, where −inf must stay an exact zero.
template <class Derived>
auto exp_exact(const Eigen::DenseBase<Derived>& x) {
  return x.derived().unaryExpr([](double v) { return std::exp(v); });
}

// a·b with every output entry summed in order over a's columns, one row at a
// time: a row's product is the same bits whatever the other rows (a GEMM's
// blocking, and its vectorised tail for the last rows, are not). For the
// small projections applied to a recording and to a stream frame by frame
// (LDA, PCA), so that both agree exactly.
inline RowMatrix multiply_rows(const Eigen::Ref<const RowMatrix>& a, const Eigen::MatrixXd& b) {
  const RowMatrix bt = b.transpose();  // row j = column j of b, contiguous
  RowMatrix out(a.rows(), b.cols());
  for (Eigen::Index t = 0; t < a.rows(); ++t) {
    const double* x = a.row(t).data();
    for (Eigen::Index j = 0; j < b.cols(); ++j) {
      const double* column = bt.row(j).data();
      double s = 0.0;
      for (Eigen::Index i = 0; i < a.cols(); ++i) s += x[i] * column[i];
      out(t, j) = s;
    }
  }
  return out;
}

// Caller-owned scratch memory (one per thread): a fixed set of slots, each
// growing only, so that a kernel called in a loop allocates on its first call
// at most. Slots 0–1 belong to the Gaussian kernels, 2–7 to forward-backward,
// 8–10 to their callers, 11 to hmm::Emissions (mixed density forms); the two
// single-precision slots to the natural form in single precision.
class Workspace {
 public:
  static constexpr std::size_t kSlots = 12;
  double* reserve(std::size_t count, std::size_t slot = 0) {
    auto& buffer = slots_.at(slot);
    if (buffer.size() < count) buffer.resize(count);
    return buffer.data();
  }
  // Single-precision slots (0: features, 1: results).
  static constexpr std::size_t kSingleSlots = 2;
  float* reserve_single(std::size_t count, std::size_t slot = 0) {
    auto& buffer = single_slots_.at(slot);
    if (buffer.size() < count) buffer.resize(count);
    return buffer.data();
  }
  // One slot of indices, for gathers.
  Eigen::Index* reserve_indices(std::size_t count) {
    if (indices_.size() < count) indices_.resize(count);
    return indices_.data();
  }

 private:
  std::array<std::vector<double, Eigen::aligned_allocator<double>>, kSlots> slots_;
  std::array<std::vector<float, Eigen::aligned_allocator<float>>, kSingleSlots> single_slots_;
  std::vector<Eigen::Index> indices_;
};

}  // namespace avmap
