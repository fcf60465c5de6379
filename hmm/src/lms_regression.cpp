// LMS-HMM's regressions (lms_regression.hpp).
#include "lms_regression.hpp"

#include "avmap/kernels/regularize.hpp"

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include <cmath>

namespace avmap::hmm::detail {

LmsRegression::LmsRegression(const GmmHmm& joint, int d) : mixtures_(joint.mixtures), offsets_(joint.dim - d, joint.components()) {
  const int kv = joint.dim - d;
  regression_.resize(std::size_t(joint.components()));
  for (int k = 0; k < joint.components(); ++k) {
    const Eigen::MatrixXd u = joint.covariance_of(k);
    const Eigen::LLT<Eigen::MatrixXd> aa = kernels::cholesky(u.topLeftCorner(d, d), fmt::format("LMS-HMM: audio covariance of component {}", k));
    regression_[std::size_t(k)] = aa.solve(u.topRightCorner(d, kv)).transpose();
    offsets_.col(k) = joint.means.col(k).tail(kv) - regression_[std::size_t(k)] * joint.means.col(k).head(d);
  }
}

RowMatrix LmsRegression::conditional_mean(ConstRowMatrixRef audio, std::span<const int> states, const RowMatrix& audio_log_joint) const {
  const Eigen::Index kv = offsets_.rows();
  const int m = mixtures_;
  RowMatrix out(audio.rows(), kv);
  Eigen::VectorXd weights(m), v(kv), a(audio.cols());  // no allocation per frame
  for (Eigen::Index t = 0; t < audio.rows(); ++t) {
    const int j = states[std::size_t(t)];
    const double top = audio_log_joint.row(t).segment(j * m, m).maxCoeff();
    for (int c = 0; c < m; ++c) weights(c) = std::exp(audio_log_joint(t, j * m + c) - top);
    weights /= weights.sum();
    a = audio.row(t).transpose();
    v.setZero();
    for (int c = 0; c < m; ++c) {
      const int k = j * m + c;
      v += weights(c) * offsets_.col(k);
      v.noalias() += weights(c) * (regression_[std::size_t(k)] * a);
    }
    out.row(t) = v.transpose();
  }
  return out;
}

}  // namespace avmap::hmm::detail
