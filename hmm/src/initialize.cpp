#include "avmap/hmm/initialize.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace avmap::hmm {
namespace {

// Squared distances of every point to every centre, n×k, in blocks:
// ‖x‖² − 2 xᵀc + ‖c‖² (points shifted to their mean for accuracy).
void assign(ConstRowMatrixRef points, const Eigen::MatrixXd& centers, std::vector<int>& labels,
            Eigen::VectorXd& best_distance) {
  const Eigen::Index n = points.rows();
  const Eigen::RowVectorXd center_norms = centers.colwise().squaredNorm();
  constexpr Eigen::Index kBlock = 1024;
  Eigen::MatrixXd dots;
  for (Eigen::Index b = 0; b < n; b += kBlock) {
    const Eigen::Index rows = std::min(kBlock, n - b);
    dots.noalias() = points.middleRows(b, rows) * centers;
    for (Eigen::Index i = 0; i < rows; ++i) {
      const double x2 = points.row(b + i).squaredNorm();
      int best = 0;
      double best_d = std::numeric_limits<double>::infinity();
      for (Eigen::Index c = 0; c < centers.cols(); ++c) {
        const double d = x2 - 2.0 * dots(i, c) + center_norms(c);
        if (d < best_d) {
          best_d = d;
          best = static_cast<int>(c);
        }
      }
      labels[std::size_t(b + i)] = best;
      best_distance(b + i) = std::max(best_d, 0.0);
    }
  }
}

}  // namespace

KMeansResult kmeans(ConstRowMatrixRef raw_points, int k, std::uint64_t seed, int iterations) {
  const Eigen::Index n = raw_points.rows();
  const Eigen::Index d = raw_points.cols();
  if (n < 1) fail("kmeans: no points");
  if (k < 1) fail("kmeans: k must be at least 1, got {}", k);
  const Eigen::RowVectorXd origin = raw_points.colwise().mean();
  const RowMatrix points = raw_points.rowwise() - origin;
  std::mt19937_64 rng(seed);

  // Greedy k-means++ seeding (as scikit-learn): each next centre is the best,
  // by total potential Σ D(x)², of 2 + ⌊log k⌋ candidates drawn ∝ D(x)².
  const int trials = 2 + int(std::log(double(k)));
  Eigen::MatrixXd centers(d, k);
  Eigen::VectorXd distance(n), candidate_distance(n), best_distance(n);
  centers.col(0) = points.row(std::uniform_int_distribution<Eigen::Index>(0, n - 1)(rng)).transpose();
  distance = (points.rowwise() - centers.col(0).transpose()).rowwise().squaredNorm();
  for (int c = 1; c < k; ++c) {
    const double total = distance.sum();
    double best_potential = std::numeric_limits<double>::infinity();
    Eigen::Index best = 0;
    for (int trial = 0; trial < trials; ++trial) {
      Eigen::Index chosen = 0;
      if (total > 0.0) {
        double target = std::uniform_real_distribution<double>(0.0, total)(rng);
        for (chosen = 0; chosen < n - 1; ++chosen) {
          target -= distance(chosen);
          if (target < 0.0) break;
        }
      } else {
        chosen = std::uniform_int_distribution<Eigen::Index>(0, n - 1)(rng);
      }
      candidate_distance = distance.cwiseMin((points.rowwise() - points.row(chosen)).rowwise().squaredNorm());
      const double potential = candidate_distance.sum();
      if (potential < best_potential) {
        best_potential = potential;
        best = chosen;
        best_distance = candidate_distance;
      }
    }
    centers.col(c) = points.row(best).transpose();
    distance = best_distance;
  }

  KMeansResult result;
  result.labels.assign(std::size_t(n), 0);
  std::vector<int> previous;
  for (int it = 0; it < std::max(iterations, 1); ++it) {
    assign(points, centers, result.labels, distance);
    if (result.labels == previous) break;
    previous = result.labels;
    Eigen::MatrixXd sums = Eigen::MatrixXd::Zero(d, k);
    std::vector<Eigen::Index> counts(std::size_t(k), 0);
    for (Eigen::Index i = 0; i < n; ++i) {
      sums.col(result.labels[std::size_t(i)]) += points.row(i).transpose();
      ++counts[std::size_t(result.labels[std::size_t(i)])];
    }
    for (int c = 0; c < k; ++c) {
      if (counts[std::size_t(c)] > 0) {
        centers.col(c) = sums.col(c) / double(counts[std::size_t(c)]);
      } else {
        // Empty cluster: re-seed at the point farthest from its centre.
        Eigen::Index far = 0;
        distance.maxCoeff(&far);
        centers.col(c) = points.row(far).transpose();
        distance(far) = 0.0;
      }
    }
  }
  assign(points, centers, result.labels, distance);
  result.sizes.assign(std::size_t(k), 0);
  for (int label : result.labels) ++result.sizes[std::size_t(label)];
  result.centers = centers.colwise() + origin.transpose();
  return result;
}

Eigen::VectorXd global_variance(const SequenceSet& data) {
  const auto& x = data.frames();
  const Eigen::RowVectorXd mean = x.colwise().mean();
  return ((x.rowwise() - mean).colwise().squaredNorm() / double(x.rows())).transpose();
}

GmmHmm initialize_model(const SequenceSet& data, int states, int mixtures, CovarianceType covariance,
                        Topology topology, const InitializationOptions& options) {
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
        kernels::regularize_covariance(u, variance, options.regularization);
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

}  // namespace avmap::hmm
