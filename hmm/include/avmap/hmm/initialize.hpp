// k-means (with k-means++ seeding) and the initial GMM-HMM built from it.
#pragma once

#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"
#include "avmap/kernels/regularize.hpp"

#include <cstdint>
#include <vector>

namespace avmap::hmm {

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

// Per-dimension population variance of all frames.
Eigen::VectorXd global_variance(const SequenceSet& data);

struct InitializationOptions {
  std::uint64_t seed = 0;
  int kmeans_iterations = 25;
  kernels::CovarianceRegularization regularization;
};

// The starting model for Baum-Welch (SPEC §1.1):
// - ergodic: k-means of all frames into N clusters gives each frame a state;
//   π and A are the smoothed (add-one) counts of first labels and label
//   transitions;
// - left-to-right: each sequence is cut into N equal segments; π = [1 0 … 0],
//   a_jj = 1 − 1/L_j, a_j,j+1 = 1/L_j for the mean segment length L_j.
// Within each state, k-means into M clusters gives the components' weights,
// means and (regularised) covariances.
GmmHmm initialize_model(const SequenceSet& data, int states, int mixtures, CovarianceType covariance,
                        Topology topology, const InitializationOptions& options = {});

}  // namespace avmap::hmm
