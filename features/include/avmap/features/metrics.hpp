// Prediction scores of Fu et al. 2005 eq. 8, per output dimension:
//   normalised MSE  ε = (1/T) Σ_t (v̂_t − v_t)² / σ_v²,
//   correlation     ρ = (1/T) Σ_t (v_t − μ_v)(v̂_t − μ_v̂) / (σ_v σ_v̂),
// with σ the population standard deviations, per sentence and pooled over
// all frames of all sentences. A constant truth or prediction makes ρ (and
// for the truth ε) undefined: NaN. Constant means a variance within the
// rounding of the moments it is computed from (4 T ε of the mean square
// about the truth mean): otherwise the rounding of a constant prediction
// would decide whether its ρ is NaN or noise.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <vector>

namespace avmap::features {

struct Scores {
  Eigen::VectorXd nmse;         // per dimension
  Eigen::VectorXd correlation;  // per dimension
};

struct Evaluation {
  std::vector<Scores> per_sentence;
  Scores pooled;              // over all frames of all sentences
  Scores sentence_mean;       // mean over sentences of the per-sentence scores
};

Scores score(ConstRowMatrixRef predicted, ConstRowMatrixRef truth);

// Throws avmap::Error if the lists differ in length or a pair in shape.
// With mean_filter, predictions are first smoothed by mean_filter3 (Fig. 4).
Evaluation evaluate(const std::vector<RowMatrix>& predicted, const std::vector<RowMatrix>& truth, bool mean_filter = false);

// Three-frame moving average, v'_t = (v_{t−1} + v_t + v_{t+1}) / 3, over the
// frames that exist at the edges.
RowMatrix mean_filter3(ConstRowMatrixRef x);

// Roughness of trajectories: the mean over frames of the squared second
// difference ‖v_{t+1} − 2 v_t + v_{t−1}‖² (t = 1…T−2 of every trajectory);
// 0 when no trajectory has three frames.
double roughness(const std::vector<RowMatrix>& trajectories);

}  // namespace avmap::features
