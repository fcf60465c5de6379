// A random full-covariance GMM-HMM for benchmarks: sticky ergodic chain
// (self-transition 0.8), means N(0, mean_scale²), covariances B Bᵀ + I with
// B_ij ~ N(0, 0.3²).
#pragma once

#include "avmap/hmm/model.hpp"

#include <random>

namespace avmap::bench {
hmm::GmmHmm random_model(int states, int mixtures, int dim, double mean_scale, std::mt19937_64& rng);
}
