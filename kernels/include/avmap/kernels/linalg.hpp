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

// A scratch buffer owned by its caller (an algorithm's named scratch struct,
// one per thread): it only grows, so that a kernel called in a loop
// allocates on its first call at most. Aligned for SIMD loads.
template <class T>
class ScratchBuffer {
 public:
  T* reserve(std::size_t count) {
    if (values_.size() < count) values_.resize(count);
    return values_.data();
  }

 private:
  std::vector<T, Eigen::aligned_allocator<T>> values_;
};

namespace kernels {
// What the batched Gaussian log-densities (gaussian.hpp) use between frames:
// each buffer named for its one use, so that no other algorithm's live data
// can share it.
struct GaussianScratch {
  ScratchBuffer<double> centred;          // Cholesky form: a block of frames minus the centre
  ScratchBuffer<double> products;         // Cholesky form: its product with the stacked inverse factors, and the norms
  ScratchBuffer<double> scaled;           // natural and diagonal forms: a block of frames, centred and scaled
  ScratchBuffer<double> features;         // natural (double) and diagonal forms: the block's feature vectors φ(x')
  ScratchBuffer<float> single_features;   // natural form in single precision: φ(x') in float
  ScratchBuffer<float> single_results;    // natural form in single precision: the float block of results
};
}  // namespace kernels

}  // namespace avmap
