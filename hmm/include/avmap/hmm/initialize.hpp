// The initial GMM-HMM for Baum-Welch, built from k-means.
#pragma once

#include "avmap/hmm/model.hpp"
#include "avmap/hmm/sequences.hpp"
#include "avmap/kernels/kmeans.hpp"
#include "avmap/kernels/regularize.hpp"

#include <cstdint>
#include <vector>

namespace avmap::hmm {

// k-means lives in kernels/ (features/ uses it too).
using kernels::KMeansResult;
using kernels::kmeans;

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

// The sequences the initial model is built from when the set is large (the
// E-step then sees every frame): every k-th sequence (0, k, 2k, …), k the
// least that keeps the sample within `bytes` of frames, but never so few that
// it holds under `min_frames` (k = 1: the whole set, as for any set within
// the bytes). A function of the lengths alone, so every process count draws
// the same sample.
inline constexpr std::size_t kInitializationSampleBytes = 64000000;  // 64 MB
std::vector<Eigen::Index> initialization_sample(const std::vector<Eigen::Index>& lengths, Eigen::Index dim, Eigen::Index min_frames,
                                                std::size_t bytes = kInitializationSampleBytes);

}  // namespace avmap::hmm
