#include "avmap/features/transforms.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/kmeans.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace avmap::features {
namespace {
RowMatrix stack(const std::vector<RowMatrix>& parts, std::string_view who) {
  if (parts.empty()) fail("{}: no training data", who);
  Eigen::Index rows = 0;
  for (const auto& p : parts) {
    if (p.cols() != parts.front().cols()) fail("{}: sequences of {} and {} dimensions", who, p.cols(), parts.front().cols());
    rows += p.rows();
  }
  if (rows == 0) fail("{}: no training frames", who);
  if (parts.front().cols() == 0) fail("{}: frames of no dimensions", who);
  for (std::size_t i = 0; i < parts.size(); ++i)
    if (!parts[i].allFinite()) fail("{}: sequence {} holds a NaN or infinite value", who, i);
  RowMatrix all(rows, parts.front().cols());
  Eigen::Index o = 0;
  for (const auto& p : parts) all.middleRows(o, p.rows()) = p, o += p.rows();
  return all;
}
}  // namespace

RowMatrix with_context(ConstRowMatrixRef a, int offset) {
  if (offset < 0) fail("with_context: negative offset {}", offset);
  const Eigen::Index t_count = a.rows(), d = a.cols();
  RowMatrix out(t_count, 3 * d);
  for (Eigen::Index t = 0; t < t_count; ++t) {
    out.row(t).segment(0, d) = a.row(std::max<Eigen::Index>(t - offset, 0));
    out.row(t).segment(d, d) = a.row(t);
    out.row(t).segment(2 * d, d) = a.row(std::min<Eigen::Index>(t + offset, t_count - 1));
  }
  return out;
}

Normalizer Normalizer::fit(const std::vector<RowMatrix>& training) {
  const RowMatrix all = stack(training, "Normalizer::fit");
  Normalizer n;
  n.mean = all.colwise().mean();
  n.scale = ((all.rowwise() - n.mean).colwise().squaredNorm() / double(all.rows())).cwiseSqrt();
  for (Eigen::Index i = 0; i < n.scale.size(); ++i)
    if (!(n.scale(i) > 0.0)) n.scale(i) = 1.0;
  return n;
}

RowMatrix Normalizer::apply(ConstRowMatrixRef x) const {
  if (x.cols() != mean.size()) fail("Normalizer: {} dimensions, fitted on {}", x.cols(), mean.size());
  return ((x.rowwise() - mean).array().rowwise() / scale.array()).matrix();
}

RowMatrix Normalizer::invert(ConstRowMatrixRef z) const {
  if (z.cols() != mean.size()) fail("Normalizer: {} dimensions, fitted on {}", z.cols(), mean.size());
  return (z.array().rowwise() * scale.array()).matrix().rowwise() + mean;
}

LinearDiscriminant LinearDiscriminant::fit(ConstRowMatrixRef x, std::span<const int> labels, int dims, double ridge) {
  const Eigen::Index n = x.rows(), d = x.cols();
  if (Eigen::Index(labels.size()) != n) fail("LinearDiscriminant::fit: {} labels for {} frames", labels.size(), n);
  if (dims < 1 || dims > d) fail("LinearDiscriminant::fit: {} dimensions requested of {}", dims, d);
  const int classes = labels.empty() ? 0 : *std::max_element(labels.begin(), labels.end()) + 1;
  if (classes < 2) fail("LinearDiscriminant::fit: need at least 2 classes, got {}", classes);
  LinearDiscriminant lda;
  lda.mean = x.colwise().mean();
  Eigen::MatrixXd class_sum = Eigen::MatrixXd::Zero(classes, d);
  Eigen::VectorXd count = Eigen::VectorXd::Zero(classes);
  for (Eigen::Index t = 0; t < n; ++t) {
    if (labels[std::size_t(t)] < 0) fail("LinearDiscriminant::fit: negative label at frame {}", t);
    class_sum.row(labels[std::size_t(t)]) += x.row(t) - lda.mean;
    count(labels[std::size_t(t)]) += 1.0;
  }
  const RowMatrix centred = x.rowwise() - lda.mean;
  const Eigen::MatrixXd total = centred.transpose() * centred;  // S_t = S_w + S_b
  Eigen::MatrixXd between = Eigen::MatrixXd::Zero(d, d);
  for (int c = 0; c < classes; ++c)
    if (count(c) > 0.0) between += class_sum.row(c).transpose() * class_sum.row(c) / count(c);
  Eigen::MatrixXd within = total - between;
  within.diagonal().array() += ridge * std::max(within.diagonal().mean(), 1e-300);
  const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> solver(between, within);
  if (solver.info() != Eigen::Success) fail("LinearDiscriminant::fit: the eigenproblem did not converge");
  // Eigen returns ascending eigenvalues, with vectors normalised so that
  // wᵀ S_w w = 1; rescale to unit within-class variance per frame.
  lda.projection = solver.eigenvectors().rightCols(dims).rowwise().reverse() * std::sqrt(double(n));
  lda.eigenvalues = solver.eigenvalues().tail(dims).reverse();
  return lda;
}

LinearDiscriminant LinearDiscriminant::fit_to_visual(ConstRowMatrixRef audio, ConstRowMatrixRef visual, int dims,
                                                     int codewords, std::uint64_t seed) {
  if (audio.rows() != visual.rows())
    fail("LinearDiscriminant::fit_to_visual: {} audio frames but {} visual frames", audio.rows(), visual.rows());
  if (codewords < 2) fail("LinearDiscriminant::fit_to_visual: need at least 2 codewords, got {}", codewords);
  if (codewords > visual.rows())
    fail("LinearDiscriminant::fit_to_visual: {} codewords for {} frames (at most one per frame)", codewords, visual.rows());
  if (!audio.allFinite() || !visual.allFinite()) fail("LinearDiscriminant::fit_to_visual: the frames hold a NaN or infinite value");
  const kernels::KMeansResult classes = kernels::kmeans(visual, codewords, seed);
  return fit(audio, classes.labels, dims);
}

RowMatrix LinearDiscriminant::apply(ConstRowMatrixRef x) const {
  if (x.cols() != mean.size()) fail("LinearDiscriminant: {} dimensions, fitted on {}", x.cols(), mean.size());
  return multiply_rows(x.rowwise() - mean, projection);
}

PrincipalComponents PrincipalComponents::fit(const std::vector<RowMatrix>& training, int dims) {
  const RowMatrix all = stack(training, "PrincipalComponents::fit");
  if (dims < 1 || dims > all.cols()) fail("PrincipalComponents::fit: {} components requested of {}", dims, all.cols());
  PrincipalComponents pca;
  pca.mean = all.colwise().mean();
  const RowMatrix centred = all.rowwise() - pca.mean;
  const Eigen::MatrixXd covariance = centred.transpose() * centred / double(all.rows());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(covariance);
  pca.components = solver.eigenvectors().rightCols(dims).rowwise().reverse();
  pca.variances = solver.eigenvalues().tail(dims).reverse();
  // A deterministic sign: the largest-magnitude loading of each component is positive.
  for (int c = 0; c < dims; ++c) {
    Eigen::Index i;
    pca.components.col(c).cwiseAbs().maxCoeff(&i);
    if (pca.components(i, c) < 0.0) pca.components.col(c) *= -1.0;
  }
  const double total = solver.eigenvalues().sum();
  pca.explained = total > 0.0 ? pca.variances.sum() / total : 1.0;
  return pca;
}

RowMatrix PrincipalComponents::project(ConstRowMatrixRef x) const {
  if (x.cols() != mean.size()) fail("PrincipalComponents: {} dimensions, fitted on {}", x.cols(), mean.size());
  return multiply_rows(x.rowwise() - mean, components);
}

RowMatrix PrincipalComponents::back_project(ConstRowMatrixRef z) const {
  if (z.cols() != components.cols()) fail("PrincipalComponents: {} components, fitted with {}", z.cols(), components.cols());
  return multiply_rows(z, components.transpose()).rowwise() + mean;
}

}  // namespace avmap::features
