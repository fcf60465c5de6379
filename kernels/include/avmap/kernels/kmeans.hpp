// k-means clustering with greedy k-means++ seeding.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <cstdint>
#include <vector>

namespace avmap::kernels {

struct KMeansResult {
  Eigen::MatrixXd centers;     // d×k
  std::vector<int> labels;     // one per point
  std::vector<Eigen::Index> sizes;
};

// Lloyd's algorithm from greedy k-means++ seeds (Arthur & Vassilvitskii 2007;
// 2 + ⌊log k⌋ candidates per centre, as scikit-learn),
// deterministic for a given seed. A cluster that empties is re-seeded at the
// point farthest from its centre. Needs at least one point.
KMeansResult kmeans(ConstRowMatrixRef points, int k, std::uint64_t seed, int iterations = 25);

}  // namespace avmap::kernels
