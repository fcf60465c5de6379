// Baum-Welch's sufficient statistics as a type (Kaldi's accumulator habit):
// a view over one flat buffer of doubles, so that a statistics block, a node
// of the reduction tree and the message that carries it between processes
// are one and the same array. Layout, for N states and K components of d
// dimensions (m = d(d+1)/2 second moments for full covariances, d diagonal):
//
//   [0]                      log-likelihood   Σ_s log p(X_s | λ)
//   [1]                      fallback count   sequences whose scaled recursion underflowed
//   [2]                      likelihood bound Σ_s of an upper bound on log p(X_s | λ) (bounded densities; else [0])
//   [3]                      exact pairs      (frame, component) pairs whose density was computed (bounded densities)
//   [4, 4 + N²)              transitions      Σ_s Σ_t ξ_t(i, j), row-major (row = from-state)
//   [.., + N)                initial          Σ_s γ_0(j)
//   [.., + K)                occupancy        n_k = Σ_t γ_t(k), every frame
//   [.., + K)                kept mass        Σ_t γ_t(k) over the frames kept by the posterior threshold
//   [.., + K)                kept pairs       how many frames were kept for component k
//   [.., + K·d)              sums             Σ_t γ_t(k) x_t (kept frames), row k
//   [.., + K·m)              second moments   Σ_t γ_t(k) (x_t − c_k)(x_t − c_k)ᵀ, row k: the lower triangle by
//                                             columns (full) or the diagonal, about c_k = the kept frames' mean
//                                             (or a given centre, when the means are not updated)
//
// A chain-less accumulator (component_statistics) has N = 0.
#pragma once

#include "avmap/hmm/model.hpp"
#include "avmap/kernels/linalg.hpp"

#include <span>
#include <vector>

namespace avmap::hmm {

struct ComponentStatistics;

struct AccumulatorShape {
  Eigen::Index states = 0, components = 0, dim = 0;
  bool full = true;  // full covariances (d(d+1)/2 second moments) or diagonal (d)

  static AccumulatorShape of(const GmmHmm& model) {
    return {model.states, model.components(), model.dim, model.covariance == CovarianceType::full};
  }
  Eigen::Index moments() const { return full ? dim * (dim + 1) / 2 : dim; }
  // Offsets of the named parts.
  Eigen::Index transitions() const { return 4; }
  Eigen::Index initial() const { return 4 + states * states; }
  Eigen::Index occupancy() const { return initial() + states; }
  Eigen::Index mass() const { return occupancy() + components; }
  Eigen::Index kept() const { return mass() + components; }
  Eigen::Index sums() const { return kept() + components; }
  Eigen::Index second() const { return sums() + components * dim; }
  Eigen::Index size() const { return second() + components * moments(); }
};

// The named parts of one accumulator's buffer (which the caller owns).
class Accumulator {
 public:
  using RowMap = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
  using ConstRowMap = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

  Accumulator(const AccumulatorShape& shape, double* data) : shape_(shape), data_(data) {}
  const AccumulatorShape& shape() const noexcept { return shape_; }
  std::span<double> values() const noexcept { return {data_, std::size_t(shape_.size())}; }

  double& log_likelihood() const noexcept { return data_[0]; }
  double& fallback_count() const noexcept { return data_[1]; }
  double& log_likelihood_bound() const noexcept { return data_[2]; }
  double& exact_pairs() const noexcept { return data_[3]; }
  RowMap transitions() const noexcept { return {data_ + shape_.transitions(), shape_.states, shape_.states}; }
  Eigen::Map<Eigen::VectorXd> initial() const noexcept { return {data_ + shape_.initial(), shape_.states}; }
  double& occupancy(Eigen::Index k) const noexcept { return data_[shape_.occupancy() + k]; }
  double& mass(Eigen::Index k) const noexcept { return data_[shape_.mass() + k]; }
  double& kept(Eigen::Index k) const noexcept { return data_[shape_.kept() + k]; }
  Eigen::Map<Eigen::VectorXd> sum(Eigen::Index k) const noexcept { return {data_ + shape_.sums() + k * shape_.dim, shape_.dim}; }
  Eigen::Map<Eigen::VectorXd> second(Eigen::Index k) const noexcept {
    return {data_ + shape_.second() + k * shape_.moments(), shape_.moments()};
  }
  // Every part but the component ones (log-likelihood to initial): the sums a block's sequences add into.
  std::span<double> chain_part() const noexcept { return {data_, std::size_t(shape_.occupancy())}; }

  // out = a ⊕ b (Chan, Golub & LeVeque 1979): counts, masses, sums and the chain's parts add; second
  // moments about each part's own mean combine as M_a + M_b + (w_a w_b / w)(μ_a − μ_b)(μ_a − μ_b)ᵀ, and
  // about given centres (`centred`) they add. out may not alias a or b. The components run in parallel
  // (TBB), each in a fixed order: the result does not depend on the thread count.
  static void merge(const Accumulator& a, const Accumulator& b, const Accumulator& out, bool centred);

  // The statistics the M-step takes: occupancy n_k, mean sum_k / mass_k and covariance second_k / mass_k
  // (a component with no kept mass: zero mean and covariance), and the kept pairs.
  ComponentStatistics finish() const;

 private:
  AccumulatorShape shape_;
  double* data_;
};

// An accumulator that owns its buffer (zeroed).
struct OwnedAccumulator {
  OwnedAccumulator() = default;  // empty: a node another rank computes
  explicit OwnedAccumulator(const AccumulatorShape& s) : values(std::size_t(s.size()), 0.0), shape(s) {}
  Accumulator view() { return {shape, values.data()}; }
  std::vector<double> values;
  AccumulatorShape shape;
};

}  // namespace avmap::hmm
