#include "avmap/kernels/kmeans.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace avmap::kernels {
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

}  // namespace avmap::kernels
