#include "avmap/hmm/initialize.hpp"

#include "avmap/hmm/baum_welch.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace avmap::hmm {
Eigen::VectorXd global_variance(const SequenceSet& data) {
  const auto& x = data.frames();
  const Eigen::RowVectorXd mean = x.colwise().mean();
  return ((x.rowwise() - mean).colwise().squaredNorm() / double(x.rows())).transpose();
}

GmmHmm initialize_model(const SequenceSet& data, int states, int mixtures, CovarianceType covariance,
                        Topology topology, const InitializationOptions& options) {
  check_trainable(states, mixtures, data, "initialize");
  validate(options.regularization, "initialize");
  if (options.kmeans_iterations < 0) fail("initialize: k-means iterations must be ≥ 0, got {}", options.kmeans_iterations);
  GmmHmm model = make_model(states, mixtures, static_cast<int>(data.dim()), covariance, topology);
  const Eigen::Index total = data.total_frames();
  const Eigen::Index d = data.dim();
  const Eigen::VectorXd variance = global_variance(data);

  // A state label per frame.
  std::vector<int> state_of(std::size_t(total), 0);
  if (topology == Topology::ergodic) {
    state_of = kmeans(data.frames(), states, options.seed, options.kmeans_iterations).labels;
    Eigen::MatrixXd counts = Eigen::MatrixXd::Ones(states, states);
    Eigen::VectorXd first = Eigen::VectorXd::Ones(states);
    for (Eigen::Index s = 0; s < data.size(); ++s) {
      const Eigen::Index o = data.offset(s);
      first(state_of[std::size_t(o)]) += 1.0;
      for (Eigen::Index t = 1; t < data.length(s); ++t)
        counts(state_of[std::size_t(o + t - 1)], state_of[std::size_t(o + t)]) += 1.0;
    }
    model.log_initial = (first / first.sum()).array().log();
    model.log_transition = (counts.array().colwise() / counts.rowwise().sum().array()).log();
  } else {
    Eigen::VectorXd segment_length = Eigen::VectorXd::Zero(states);
    for (Eigen::Index s = 0; s < data.size(); ++s) {
      const Eigen::Index o = data.offset(s);
      const Eigen::Index length = data.length(s);
      for (Eigen::Index t = 0; t < length; ++t) state_of[std::size_t(o + t)] = int(t * states / length);
    }
    for (int label : state_of) segment_length(label) += 1.0;
    segment_length /= double(data.size());
    for (int j = 0; j + 1 < states; ++j) {
      const double leave = 1.0 / std::max(segment_length(j), 1.0);
      model.log_transition(j, j) = std::log1p(-std::min(leave, 0.5));
      model.log_transition(j, j + 1) = std::log(std::min(leave, 0.5));
    }
  }

  // Components within each state.
  for (int j = 0; j < states; ++j) {
    std::vector<Eigen::Index> rows;
    for (Eigen::Index t = 0; t < total; ++t)
      if (state_of[std::size_t(t)] == j) rows.push_back(t);
    if (rows.empty()) {
      // No frame fell here: start from the global statistics.
      rows.resize(std::size_t(total));
      for (Eigen::Index t = 0; t < total; ++t) rows[std::size_t(t)] = t;
    }
    RowMatrix points(Eigen::Index(rows.size()), d);
    for (std::size_t r = 0; r < rows.size(); ++r) points.row(Eigen::Index(r)) = data.frames().row(rows[r]);
    const KMeansResult clusters = kmeans(points, mixtures, options.seed + 1 + std::uint64_t(j), options.kmeans_iterations);
    for (int m = 0; m < mixtures; ++m) {
      const int k = j * mixtures + m;
      const Eigen::Index count = clusters.sizes[std::size_t(m)];
      model.log_weights(j, m) = std::log((double(count) + 1.0) / (double(points.rows()) + mixtures));
      model.means.col(k) = clusters.centers.col(m);
      Eigen::MatrixXd u = variance.asDiagonal();
      if (count > d) {
        RowMatrix members(count, d);
        Eigen::Index r = 0;
        for (Eigen::Index i = 0; i < points.rows(); ++i)
          if (clusters.labels[std::size_t(i)] == m) members.row(r++) = points.row(i) - clusters.centers.col(m).transpose();
        u = members.transpose() * members / double(count);
      }
      if (covariance == CovarianceType::full) {
        kernels::regularize_covariance(u, variance, options.regularization, double(count));
        kernels::factor_covariance(u);
        model.covariances[std::size_t(k)] = u;
      } else {
        Eigen::VectorXd v = u.diagonal();
        kernels::regularize_variances(v, variance, options.regularization);
        kernels::repair_variances(v);
        model.variances.col(k) = v;
      }
    }
    const double norm = std::log(exp_exact(model.log_weights.row(j)).sum());
    model.log_weights.row(j).array() -= norm;
  }
  return model;
}

std::vector<Eigen::Index> initialization_sample(const std::vector<Eigen::Index>& lengths, Eigen::Index dim, Eigen::Index min_frames,
                                                std::size_t bytes) {
  double frames = 0.0;
  for (Eigen::Index l : lengths) frames += double(l);
  const double wanted = std::max(1.0, double(bytes) / (8.0 * double(std::max<Eigen::Index>(dim, 1))));
  auto every = [&](Eigen::Index k, double* held) {
    std::vector<Eigen::Index> pick;
    *held = 0.0;
    for (std::size_t s = 0; s < lengths.size(); s += std::size_t(k)) pick.push_back(Eigen::Index(s)), *held += double(lengths[s]);
    return pick;
  };
  Eigen::Index k = std::max<Eigen::Index>(1, Eigen::Index(std::ceil(frames / wanted)));
  k = std::min<Eigen::Index>(k, std::max<Eigen::Index>(1, Eigen::Index(lengths.size())));
  double held = 0.0;
  std::vector<Eigen::Index> pick = every(k, &held);
  while (k > 1 && held < double(min_frames)) pick = every(k = std::max<Eigen::Index>(1, k / 2), &held);
  return pick;
}

}  // namespace avmap::hmm
