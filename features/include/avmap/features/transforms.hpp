// Feature transforms fitted on training data and applied everywhere else
// (SPEC §2.1–2.2): tapped-delay context, per-dimension normalisation,
// Fisher's linear discriminant and principal components.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace avmap::features {

// Fu et al. 2005 eq. 9: A(k) = [a(k − offset), a(k), a(k + offset)], with the
// first/last frame repeated at the edges. T×d → T×3d.
RowMatrix with_context(ConstRowMatrixRef a, int offset = 5);

// x' = (x − mean) / scale per dimension (scale = standard deviation; 1 for a
// constant dimension).
struct Normalizer {
  Eigen::RowVectorXd mean;
  Eigen::RowVectorXd scale;
  static Normalizer fit(const std::vector<RowMatrix>& training);
  RowMatrix apply(ConstRowMatrixRef x) const;   // (x − mean) / scale, per column
  RowMatrix invert(ConstRowMatrixRef z) const;  // mean + z · scale, per column
};

// Fisher LDA (Duda, Hart & Stork, Pattern Classification, §3.8.3): the
// projection W (d × k) whose columns solve S_b w = λ (S_w + εI) w for the k
// largest λ, S_w the within-class and S_b the between-class scatter.
// Columns are scaled to unit within-class variance (wᵀ S_w w = n).
struct LinearDiscriminant {
  Eigen::RowVectorXd mean;
  Eigen::MatrixXd projection;   // d × k
  Eigen::VectorXd eigenvalues;  // k, descending
  // labels: one class per row of x, 0…C−1. Throws avmap::Error on a size
  // mismatch, fewer than 2 classes, or k > d.
  static LinearDiscriminant fit(ConstRowMatrixRef x, std::span<const int> labels, int dims, double ridge = 1e-8);
  RowMatrix apply(ConstRowMatrixRef x) const;  // (x − mean) W

  // The paper's LDA of COMB (SPEC §2.1): classes are the k-means codewords
  // (greedy k-means++, `seed`) of the frame-synchronous training visual
  // vectors; audio and visual have one row per frame.
  static LinearDiscriminant fit_to_visual(ConstRowMatrixRef audio, ConstRowMatrixRef visual, int dims = 10,
                                          int codewords = 32, std::uint64_t seed = 0);
};

// PCA to k components; least-squares back-projection (the components are
// orthonormal, so x ≈ mean + z Cᵀ).
struct PrincipalComponents {
  Eigen::RowVectorXd mean;
  Eigen::MatrixXd components;   // d × k, orthonormal columns, by decreasing variance
  Eigen::VectorXd variances;    // k
  double explained = 0.0;       // fraction of the total variance kept
  static PrincipalComponents fit(const std::vector<RowMatrix>& training, int dims);
  RowMatrix project(ConstRowMatrixRef x) const;
  RowMatrix back_project(ConstRowMatrixRef z) const;
};

}  // namespace avmap::features
