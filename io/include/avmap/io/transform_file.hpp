// Fitted feature transforms as .npz members, so that they are saved with the
// model that was trained on their output (SPEC §2.1: every transform is
// fitted on training data only and stored with the model).
//   <prefix>normalizer_mean, <prefix>normalizer_scale        (1, d)
//   <prefix>lda_mean (1, d), <prefix>lda_projection (d, k), <prefix>lda_eigenvalues (1, k)
//   <prefix>pca_mean (1, d), <prefix>pca_components (d, k), <prefix>pca_variances (1, k),
//   <prefix>pca_explained (1, 1)
//   <prefix>transform_matrix (d, d), <prefix>transform_offset (1, d)   (an affine feature transform, hmm/cmllr.hpp)
#pragma once

#include "avmap/features/transforms.hpp"
#include "avmap/hmm/cmllr.hpp"
#include "avmap/io/model_file.hpp"

#include <map>
#include <string>
#include <string_view>

namespace avmap::io {

void add_members(NpzMembers& members, const features::Normalizer& n, std::string_view prefix);
void add_members(NpzMembers& members, const features::LinearDiscriminant& lda, std::string_view prefix);
void add_members(NpzMembers& members, const features::PrincipalComponents& pca, std::string_view prefix);
void add_members(NpzMembers& members, const hmm::FeatureTransform& transform, std::string_view prefix);

// Throw avmap::Error naming `where` if a member is missing or misshapen.
features::Normalizer normalizer_from(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, std::string_view where);
features::LinearDiscriminant lda_from(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, std::string_view where);
features::PrincipalComponents pca_from(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, std::string_view where);
// Also unless the transform is `dim`-dimensional, finite and invertible.
hmm::FeatureTransform feature_transform_from(const std::map<std::string, NpyArray>& arrays, std::string_view prefix, Eigen::Index dim,
                                             std::string_view where);

}  // namespace avmap::io
