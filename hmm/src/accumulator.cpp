// Baum-Welch's sufficient statistics: merging and finishing (accumulator.hpp).
#include "avmap/hmm/accumulator.hpp"

#include "avmap/hmm/baum_welch.hpp"

#include <tbb/parallel_for.h>

namespace avmap::hmm {

void Accumulator::merge(const Accumulator& a, const Accumulator& b, const Accumulator& out, bool centred) {
  const AccumulatorShape& s = out.shape_;
  const Eigen::Index plain = s.second(), m = s.moments();
  for (Eigen::Index i = 0; i < plain; ++i) out.data_[i] = a.data_[i] + b.data_[i];
  tbb::parallel_for(Eigen::Index(0), s.components, [&](Eigen::Index k) {
    const double wa = a.mass(k), wb = b.mass(k);
    const double* ma = a.data_ + s.second() + k * m;
    const double* mb = b.data_ + s.second() + k * m;
    double* mo = out.data_ + s.second() + k * m;
    for (Eigen::Index i = 0; i < m; ++i) mo[i] = ma[i] + mb[i];
    if (centred || !(wa > 0.0) || !(wb > 0.0)) return;
    const Eigen::VectorXd delta = a.sum(k) / wa - b.sum(k) / wb;
    const double weight = wa * wb / (wa + wb);
    if (s.full) {
      Eigen::Index at = 0;
      for (Eigen::Index col = 0; col < s.dim; ++col)
        for (Eigen::Index row = col; row < s.dim; ++row) mo[at++] += weight * delta(row) * delta(col);
    } else {
      for (Eigen::Index i = 0; i < s.dim; ++i) mo[i] += weight * delta(i) * delta(i);
    }
  });
}

ComponentStatistics Accumulator::finish() const {
  const AccumulatorShape& s = shape_;
  ComponentStatistics stats;
  stats.occupancy = Eigen::Map<const Eigen::VectorXd>(data_ + s.occupancy(), s.components);
  stats.means.resize(s.dim, s.components);
  if (s.full) stats.covariances.assign(std::size_t(s.components), Eigen::MatrixXd());
  else stats.variances.resize(s.dim, s.components);
  for (Eigen::Index k = 0; k < s.components; ++k) {
    stats.kept_pairs += Eigen::Index(kept(k));
    const double w = mass(k);
    if (!(w > 0.0)) {
      stats.means.col(k).setZero();
      if (s.full) stats.covariances[std::size_t(k)] = Eigen::MatrixXd::Zero(s.dim, s.dim);
      else stats.variances.col(k).setZero();
      continue;
    }
    stats.means.col(k) = sum(k) / w;
    const double* moments = data_ + s.second() + k * s.moments();
    if (s.full) {
      Eigen::MatrixXd u(s.dim, s.dim);
      Eigen::Index at = 0;
      for (Eigen::Index col = 0; col < s.dim; ++col)
        for (Eigen::Index row = col; row < s.dim; ++row) u(row, col) = u(col, row) = moments[at++];
      stats.covariances[std::size_t(k)] = u / w;
    } else {
      stats.variances.col(k) = Eigen::Map<const Eigen::VectorXd>(moments, s.dim) / w;
    }
  }
  return stats;
}

}  // namespace avmap::hmm
