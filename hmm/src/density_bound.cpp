// Bounded densities: the previous iteration's distances carried over as bounds, and the exact pairs they
// cannot exclude (density_bound.hpp).
#include "avmap/hmm/density_bound.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Eigenvalues>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace avmap::hmm {
namespace {

constexpr double kNoPair = -std::numeric_limits<double>::infinity();
// A task computes every pair with the model's own kernel when more than this fraction must be computed.
constexpr double kDenseFraction = 1.0 / 3.0;

// Lower bounds on D in float, from the log-joints l of one frame's pairs: D = −2 (l − log_norm), lowered for the
// rounding of l by 1e-8 |l| + 1e-6, then by 1e-6 of itself so that rounding to float cannot raise it.
template <class Joint, class Norm, class Out>
void store_distances(const Joint& joint, const Norm& log_norm, Out&& out) {
  const auto lowered = -2.0 * (joint - log_norm) - (1e-8 * joint.abs() + 1e-6);
  out = (lowered.max(0.0) * (1.0 - 1e-6)).template cast<float>();
}

}  // namespace

void DensityBound::validate(const GmmHmm& model, double margin, std::string_view who) {
  if (model.covariance != CovarianceType::full) fail("{}: bounded densities need full covariances", who);
  if (!(margin > 0.0) || !std::isfinite(margin)) fail("{}: the bound's margin must be finite and > 0 nats, got {}", who, margin);
}

DensityBound::DensityBound(const GmmHmm& model, std::span<const Eigen::MatrixXd> lower, const Eigen::MatrixXd& previous_means,
                           std::span<const Eigen::MatrixXd> previous_lower, double margin)
    : dim_(model.dim), count_(model.components()), margin_(margin), means_(model.means) {
  validate(model, margin, "bounded densities");
  const Eigen::Index d = dim_;
  const bool previous = !previous_lower.empty();
  if (previous && (previous_means.rows() != d || previous_means.cols() != count_ || Eigen::Index(previous_lower.size()) != count_))
    fail("bounded densities: the previous model has another shape");
  log_norm_.resize(count_);
  for (int k = 0; k < count_; ++k)
    log_norm_(k) = model.log_weights(k / model.mixtures, k % model.mixtures) + kernels::log_normalizer(lower[std::size_t(k)]);
  if (!previous) return;  // every pair goes through the model's own kernel: no whitening, no bound
  whitening_.resize(std::size_t(count_));
  shrink_.resize(std::size_t(count_));
  shift_.resize(std::size_t(count_));
  tbb::parallel_for(0, count_, [&](int k) {
    const Eigen::MatrixXd& l = lower[std::size_t(k)];
    whitening_[std::size_t(k)] = l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(d, d)).transpose();
    // s² = 1/‖R° L‖₂² = 1/λ_max((R° L)ᵀ (R° L)), lowered for the eigensolver's rounding (backward stable: within a
    // few ε of the largest eigenvalue); δ = ‖R° (μ − μ°)‖, raised likewise.
    const auto old = previous_lower[std::size_t(k)].triangularView<Eigen::Lower>();
    const Eigen::MatrixXd change = old.solve(l);
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(change.transpose() * change, Eigen::EigenvaluesOnly);
    const double largest = eigen.eigenvalues().maxCoeff();
    shrink_[std::size_t(k)] = eigen.info() == Eigen::Success && largest > 0.0 ? (1.0 - 1e-9 - 1e-10 * double(d)) / largest : 0.0;
    shift_[std::size_t(k)] = old.solve(Eigen::VectorXd(model.means.col(k) - previous_means.col(k))).norm() * (1.0 + 1e-12 * double(d));
  });
}

// joint(t, k) for the frames `rows` of one component: log_norm − ½ ‖(x_t − μ_k) R_kᵀ‖², the frames gathered so
// that the whitening is one triangular product; upper(t, k) and distances(t, k) follow.
void DensityBound::compute(ConstRowMatrixRef frames, int component, std::span<const Eigen::Index> rows, RowMatrixRef joint,
                           RowMatrixRef upper, Eigen::Ref<DistanceMatrix> distances, BoundScratch& scratch) const {
  if (rows.empty()) return;
  const Eigen::Index n = Eigen::Index(rows.size()), d = dim_;
  RowMap gathered(scratch.gathered.reserve(std::size_t(n * d)), n, d);
  RowMap product(scratch.product.reserve(std::size_t(n * d)), n, d);
  const Eigen::RowVectorXd mean = means_.col(component).transpose();
  for (Eigen::Index i = 0; i < n; ++i) gathered.row(i) = frames.row(rows[std::size_t(i)]) - mean;
  product.noalias() = gathered * whitening_[std::size_t(component)].triangularView<Eigen::Upper>();
  const double norm = log_norm_(component);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index t = rows[std::size_t(i)];
    const double l = norm - 0.5 * product.row(i).squaredNorm();
    joint(t, component) = upper(t, component) = l;
    Eigen::Array<float, 1, 1> stored;
    store_distances(Eigen::Array<double, 1, 1>(l), Eigen::Array<double, 1, 1>(norm), stored);
    distances(t, component) = stored(0);
  }
}

void DensityBound::record_exact(ConstRowMatrixRef joint, Eigen::Ref<DistanceMatrix> distances) const {
  for (Eigen::Index t = 0; t < joint.rows(); ++t) store_distances(joint.row(t).array(), log_norm_.array(), distances.row(t).array());
}

Eigen::Index DensityBound::log_joint(const Emissions& exact, ConstRowMatrixRef frames, Eigen::Ref<DistanceMatrix> distances,
                                     RowMatrixRef joint, RowMatrixRef upper, BoundScratch& scratch) const {
  const Eigen::Index t_count = frames.rows(), k_count = count_;
  const auto dense = [&] {
    exact.log_joint(frames, joint, scratch.emissions);
    upper = joint;
    record_exact(joint, distances);
    return t_count * k_count;
  };
  if (!has_previous()) return dense();

  // The bounds D ≥ s² max(0, √D° − δ)², and per frame the component of the largest log-joint bound.
  const Eigen::Map<const Eigen::ArrayXXd> shrink(shrink_.data(), 1, k_count), shift(shift_.data(), 1, k_count);
  scratch.best.resize(std::size_t(t_count));
  Eigen::ArrayXXd bound(1, k_count);
  for (Eigen::Index t = 0; t < t_count; ++t) {
    bound = shrink * (distances.row(t).cast<double>().array().sqrt() - shift).max(0.0).square();
    distances.row(t) = (bound * (1.0 - 1e-6)).cast<float>();
    upper.row(t) = log_norm_.array() - 0.5 * bound;
    Eigen::Index best = 0;
    upper.row(t).maxCoeff(&best);
    scratch.best[std::size_t(t)] = int(best);
  }
  // A pair can be skipped only if its bound is below its frame's best bound less the margin: when too few are, the
  // task takes the dense kernel before computing anything.
  Eigen::Index possible = 0;
  for (Eigen::Index t = 0; t < t_count; ++t)
    possible += (upper.row(t).array() >= upper(t, scratch.best[std::size_t(t)]) - margin_).count();
  if (double(possible) > kDenseFraction * double(t_count * k_count)) return dense();
  // The best bound's pairs, exactly; then every pair that bound cannot exclude. Too many: all of the task.
  joint.setConstant(kNoPair);
  scratch.frames.resize(std::size_t(count_));
  for (auto& list : scratch.frames) list.clear();
  for (Eigen::Index t = 0; t < t_count; ++t) scratch.frames[std::size_t(scratch.best[std::size_t(t)])].push_back(t);
  for (int k = 0; k < count_; ++k) compute(frames, k, scratch.frames[std::size_t(k)], joint, upper, distances, scratch);
  Eigen::Index computed = t_count;
  for (auto& list : scratch.frames) list.clear();
  for (Eigen::Index t = 0; t < t_count; ++t) {
    const int best = scratch.best[std::size_t(t)];
    const double threshold = joint(t, best) - margin_;
    const double* u = upper.row(t).data();
    for (int k = 0; k < count_; ++k)
      if (k != best && !(u[k] < threshold)) {
        scratch.frames[std::size_t(k)].push_back(t);
        ++computed;
      }
  }
  if (double(computed) > kDenseFraction * double(t_count * k_count)) return dense();
  for (int k = 0; k < count_; ++k) compute(frames, k, scratch.frames[std::size_t(k)], joint, upper, distances, scratch);
  return computed;
}

}  // namespace avmap::hmm
