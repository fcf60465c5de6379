#include "avmap/io/transform_file.hpp"

#include "avmap/kernels/error.hpp"

namespace avmap::io {
namespace {

void add(NpzMembers& members, std::string_view prefix, std::string_view name, const Eigen::MatrixXd& m) {
  const RowMatrix row_major = m;
  members.emplace_back(std::string(prefix) + std::string(name), format_npy(row_major.data(), {m.rows(), m.cols()}));
}

Eigen::MatrixXd get(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, std::string_view name,
                    std::string_view where, Eigen::Index rows = -1) {
  const std::string key = std::string(prefix) + std::string(name);
  const auto it = arrays.find(key);
  if (it == arrays.end()) fail("{}: transform member '{}' is missing", where, key);
  if (it->second.shape.size() != 2) fail("{}: transform member '{}' is not 2-D", where, key);
  if (rows >= 0 && it->second.shape[0] != rows)
    fail("{}: transform member '{}' has {} rows, expected {}", where, key, it->second.shape[0], rows);
  const std::vector<double> v = it->second.to_doubles(where);
  return Eigen::Map<const RowMatrix>(v.data(), it->second.shape[0], it->second.shape[1]);
}

}  // namespace

void add_members(NpzMembers& members, const features::Normalizer& n, std::string_view prefix) {
  add(members, prefix, "normalizer_mean", n.mean);
  add(members, prefix, "normalizer_scale", n.scale);
}

void add_members(NpzMembers& members, const features::LinearDiscriminant& lda, std::string_view prefix) {
  add(members, prefix, "lda_mean", lda.mean);
  add(members, prefix, "lda_projection", lda.projection);
  add(members, prefix, "lda_eigenvalues", lda.eigenvalues.transpose());
}

void add_members(NpzMembers& members, const hmm::FeatureTransform& t, std::string_view prefix) {
  add(members, prefix, "transform_matrix", t.matrix);
  add(members, prefix, "transform_offset", t.offset.transpose());
}

hmm::FeatureTransform feature_transform_from(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, Eigen::Index dim,
                                             std::string_view where) {
  hmm::FeatureTransform t;
  t.matrix = get(arrays, prefix, "transform_matrix", where, dim);
  t.offset = get(arrays, prefix, "transform_offset", where, 1).transpose();
  hmm::validate(t, dim, where);
  return t;
}

void add_members(NpzMembers& members, const features::PrincipalComponents& pca, std::string_view prefix) {
  add(members, prefix, "pca_mean", pca.mean);
  add(members, prefix, "pca_components", pca.components);
  add(members, prefix, "pca_variances", pca.variances.transpose());
  add(members, prefix, "pca_explained", Eigen::MatrixXd::Constant(1, 1, pca.explained));
}

features::Normalizer normalizer_from(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, std::string_view where) {
  features::Normalizer n;
  n.mean = get(arrays, prefix, "normalizer_mean", where, 1);
  n.scale = get(arrays, prefix, "normalizer_scale", where, 1);
  if (n.scale.size() != n.mean.size() || !(n.scale.array() > 0.0).all() || !n.scale.allFinite() || !n.mean.allFinite())
    fail("{}: inconsistent normalizer under '{}'", where, prefix);
  return n;
}

features::LinearDiscriminant lda_from(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, std::string_view where) {
  features::LinearDiscriminant lda;
  lda.mean = get(arrays, prefix, "lda_mean", where, 1);
  lda.projection = get(arrays, prefix, "lda_projection", where, lda.mean.size());
  lda.eigenvalues = get(arrays, prefix, "lda_eigenvalues", where, 1).transpose();
  if (lda.eigenvalues.size() != lda.projection.cols() || lda.projection.cols() < 1) fail("{}: inconsistent LDA under '{}'", where, prefix);
  for (const auto& [name, finite] : {std::pair{"lda_mean", lda.mean.allFinite()}, std::pair{"lda_projection", lda.projection.allFinite()},
                                      std::pair{"lda_eigenvalues", lda.eigenvalues.allFinite()}})
    if (!finite) fail("{}: transform member '{}{}' holds a NaN or infinite value", where, prefix, name);
  return lda;
}

features::PrincipalComponents pca_from(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, std::string_view where) {
  features::PrincipalComponents pca;
  pca.mean = get(arrays, prefix, "pca_mean", where, 1);
  pca.components = get(arrays, prefix, "pca_components", where, pca.mean.size());
  pca.variances = get(arrays, prefix, "pca_variances", where, 1).transpose();
  pca.explained = get(arrays, prefix, "pca_explained", where, 1)(0, 0);
  if (pca.variances.size() != pca.components.cols() || pca.components.cols() < 1) fail("{}: inconsistent PCA under '{}'", where, prefix);
  for (const auto& [name, finite] : {std::pair{"pca_mean", pca.mean.allFinite()}, std::pair{"pca_components", pca.components.allFinite()}})
    if (!finite) fail("{}: transform member '{}{}' holds a NaN or infinite value", where, prefix, name);
  if (!pca.variances.allFinite() || (pca.variances.array() < 0.0).any())
    fail("{}: transform member '{}pca_variances' must hold finite, non-negative variances", where, prefix);
  if (!(pca.explained >= 0.0 && pca.explained <= 1.0 + 1e-9))
    fail("{}: transform member '{}pca_explained' = {} is not a fraction", where, prefix, pca.explained);
  return pca;
}

}  // namespace avmap::io
