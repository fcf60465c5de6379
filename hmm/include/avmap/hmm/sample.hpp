// Drawing sequences from a GMM-HMM (for tests, benchmarks and the demo).
#pragma once

#include "avmap/hmm/model.hpp"
#include "avmap/kernels/linalg.hpp"

#include <cstdint>
#include <random>
#include <vector>

namespace avmap::hmm {

struct SampledSequence {
  RowMatrix frames;                 // T×d
  std::vector<int> states;          // q_t
  std::vector<int> components;      // mixture m at t
};

// One sequence of `length` frames drawn from the model with `rng`.
SampledSequence sample(const GmmHmm& model, Eigen::Index length, std::mt19937_64& rng);

}  // namespace avmap::hmm
