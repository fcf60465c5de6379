// LMS-HMM's regressions (Fu et al. §III-B): per component of the joint
// model on [a; v], v̂ = offset_k + R_k a with R_k = U^va_k (U^aa_k)⁻¹ and
// offset_k = μ^v_k − R_k μ^a_k; a frame's estimate E[v | a, q] weighs its
// state's components by their audio posteriors. Private to hmm/.
#pragma once

#include "avmap/hmm/model.hpp"
#include "avmap/kernels/linalg.hpp"

#include <span>
#include <vector>

namespace avmap::hmm::detail {

class LmsRegression {
 public:
  // `joint` on [a; v], a of dimension d.
  LmsRegression(const GmmHmm& joint, int d);

  // E[v | a, q] of every frame, from the audio log-joints of its state's components.
  RowMatrix conditional_mean(ConstRowMatrixRef audio, std::span<const int> states, const RowMatrix& audio_log_joint) const;

 private:
  int mixtures_ = 1;
  std::vector<Eigen::MatrixXd> regression_;  // K of kv × d: R_k
  Eigen::MatrixXd offsets_;                  // kv × K
};

}  // namespace avmap::hmm::detail
