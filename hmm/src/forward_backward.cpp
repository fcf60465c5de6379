#include "avmap/hmm/forward_backward.hpp"

#include "avmap/kernels/error.hpp"

#include "avmap/kernels/simd.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace avmap::hmm {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Recursion {
  const Chain& chain;
  int mixtures;
  Eigen::Index frames;
  RowMap emission;  // T×N: e_t(j) = Σ_m exp(l_t(j, m) − m_t), clamped ≤ 1 per component
  RowMap alpha;     // T×N: α̂_t, each row summing to one

  Recursion(const Chain& c, int m, Eigen::Index t, ForwardBackwardScratch& scratch)
      : chain(c),
        mixtures(m),
        frames(t),
        emission(scratch.emission.reserve(std::size_t(t * c.states)), t, c.states),
        alpha(scratch.alpha.reserve(std::size_t(t * c.states)), t, c.states) {}

  // The forward pass. On return log_joint holds exp(l_t(k) − m_t) (≤ 1).
  ForwardBackwardResult forward(RowMatrixRef log_joint, ForwardBackwardScratch& scratch) {
    const int n = chain.states;
    const int m = mixtures;
    const Eigen::Index k = Eigen::Index(n) * m;
    Eigen::Map<Eigen::VectorXd> predicted(scratch.predicted.reserve(std::size_t(n)), n);
    ForwardBackwardResult result;
    for (Eigen::Index t = 0; t < frames; ++t) {
      double* l = log_joint.row(t).data();
      if (t == 0)
        predicted = chain.initial;
      else
        predicted.noalias() = chain.transition.transpose() * alpha.row(t - 1).transpose();
      // Shift by the largest log-joint among the states reachable at t, so
      // that a reachable state always keeps a representable emission.
      bool all_reachable = true;
      for (int j = 0; j < n; ++j) all_reachable = all_reachable && predicted(j) > 0.0;
      double shift = -kInf;
      if (all_reachable) {
        shift = kernels::max({l, std::size_t(k)});
      } else {
        for (int j = 0; j < n; ++j) {
          if (!(predicted(j) > 0.0)) continue;
          const double best = m == 1 ? l[j] : kernels::max({l + j * m, std::size_t(m)});
          shift = std::max(shift, best);
        }
      }
      if (!std::isfinite(shift)) return {-kInf, true};
      // Unreachable states may exceed the shift; their mass is multiplied by
      // zero below, and clamping at one keeps the backward pass finite.
      double* e = emission.row(t).data();
      if (m == 1) {
        kernels::exp_shifted({l, std::size_t(k)}, shift, {l, std::size_t(k)});
        for (Eigen::Index c = 0; c < k; ++c) e[c] = l[c] = std::min(l[c], 1.0);
      } else {
        kernels::clamped_exp_sums({l, std::size_t(k)}, shift, std::size_t(m), {l, std::size_t(k)}, {e, std::size_t(n)});
      }
      double total = 0.0;
      for (int j = 0; j < n; ++j) {
        const double a = predicted(j) * e[j];
        alpha(t, j) = a;
        total += a;
      }
      if (!(total > 0.0) || !std::isfinite(total)) return {-kInf, true};
      alpha.row(t) /= total;
      result.log_likelihood += shift + std::log(total);
    }
    return result;
  }
};

}  // namespace

Chain make_chain(const GmmHmm& model) {
  Chain c;
  c.states = model.states;
  c.log_initial = model.log_initial;
  c.initial = exp_exact(model.log_initial);
  c.transition = exp_exact(model.log_transition);
  c.log_transition_rows = model.log_transition;
  return c;
}

ForwardBackwardResult forward_log_likelihood(const Chain& chain, int mixtures, RowMatrixRef log_joint,
                                             ForwardBackwardScratch& scratch) {
  Recursion recursion(chain, mixtures, log_joint.rows(), scratch);
  return recursion.forward(log_joint, scratch);
}

ForwardBackwardResult forward_backward(const Chain& chain, int mixtures, RowMatrixRef log_joint,
                                       RowMatrixRef state_posteriors, Eigen::Ref<Eigen::MatrixXd> transition_counts,
                                       ForwardBackwardScratch& scratch) {
  const Eigen::Index t_count = log_joint.rows();
  const int n = chain.states;
  const int m = mixtures;
  Recursion recursion(chain, mixtures, t_count, scratch);
  ForwardBackwardResult result = recursion.forward(log_joint, scratch);
  if (result.underflow) return result;
  const RowMap& emission = recursion.emission;
  const RowMap& alpha = recursion.alpha;
  const bool counting = transition_counts.size() > 0;  // an empty transition_counts: not wanted

  // Backward pass, β̂_t normalised to sum one. next_mass row t holds
  // u_{t+1} = e_{t+1} ∘ β̂_{t+1}, scaled_alpha row t holds α̂_t / z_t, where
  // z_t = Σ_ij α̂_t(i) a_ij u_{t+1}(j) normalises ξ_t.
  RowMap beta(scratch.beta.reserve(std::size_t(t_count * n)), t_count, n);
  RowMap next_mass(scratch.next_mass.reserve(std::size_t(std::max<Eigen::Index>(t_count - 1, 1) * n)),
                   std::max<Eigen::Index>(t_count - 1, 0), n);
  RowMap scaled_alpha(scratch.scaled_alpha.reserve(std::size_t(std::max<Eigen::Index>(t_count - 1, 1) * n)),
                      std::max<Eigen::Index>(t_count - 1, 0), n);
  Eigen::Map<Eigen::VectorXd> raw(scratch.backward_product.reserve(std::size_t(n)), n);
  beta.row(t_count - 1).setConstant(1.0 / n);
  for (Eigen::Index t = t_count - 2; t >= 0; --t) {
    next_mass.row(t) = emission.row(t + 1).cwiseProduct(beta.row(t + 1));
    raw.noalias() = chain.transition * next_mass.row(t).transpose();
    const double z = alpha.row(t).dot(raw);
    const double r = raw.sum();
    if (!(z > 0.0) || !(r > 0.0) || !std::isfinite(z)) return {-kInf, true};
    if (counting) scaled_alpha.row(t) = alpha.row(t) / z;
    beta.row(t) = raw.transpose() / r;
  }
  if (counting && t_count > 1)
    transition_counts.array() += chain.transition.array() * (scaled_alpha.transpose() * next_mass).array();

  // Posteriors: γ_t(j) ∝ α̂_t(j) β̂_t(j); γ_t(j, m) = γ_t(j) e_t(j, m) / e_t(j).
  for (Eigen::Index t = 0; t < t_count; ++t) {
    auto gamma = state_posteriors.row(t);
    gamma = alpha.row(t).cwiseProduct(beta.row(t));
    const double total = gamma.sum();
    if (!(total > 0.0)) return {-kInf, true};
    gamma /= total;
    double* l = log_joint.row(t).data();
    if (m == 1) {
      std::copy(gamma.data(), gamma.data() + n, l);
      continue;
    }
    for (int j = 0; j < n; ++j) {
      const double e = emission(t, j);
      const double scale = e > 0.0 ? gamma(j) / e : 0.0;
      for (int c = 0; c < m; ++c) l[j * m + c] *= scale;
    }
  }
  return result;
}

OnlineViterbi::OnlineViterbi(const Chain& chain, int mixtures, Eigen::Index history)
    : chain_(&chain), mixtures_(mixtures), history_(std::max<Eigen::Index>(history, 1)), delta_(chain.states), next_(chain.states),
      state_log_(chain.states), back_(std::size_t(history_) * std::size_t(chain.states), 0) {}

void OnlineViterbi::push(std::span<const double> log_joint) {
  const int n = chain_->states, m = mixtures_;
  if (Eigen::Index(log_joint.size()) != Eigen::Index(n) * m)
    fail("OnlineViterbi: {} log-joints for {} states of {} mixtures", log_joint.size(), n, m);
  if (m == 1) std::copy(log_joint.begin(), log_joint.end(), state_log_.data());
  else kernels::log_sum_exp_segments(log_joint, std::size_t(m), {state_log_.data(), std::size_t(n)});
  if (frames_ == 0) {
    delta_ = chain_->log_initial + state_log_;
  } else {
    std::int32_t* back = back_.data() + (frames_ % history_) * n;
    kernels::max_plus({delta_.data(), std::size_t(n)}, chain_->log_transition_rows.data(), {next_.data(), std::size_t(n)},
                      {back, std::size_t(n)});
    delta_ = next_ + state_log_;
  }
  ++frames_;
}

int OnlineViterbi::best_state() const {
  int best = 0;
  for (int j = 1; j < chain_->states; ++j)
    if (delta_(j) > delta_(best)) best = j;
  return best;
}

double OnlineViterbi::best_log_probability() const { return delta_(best_state()); }

void OnlineViterbi::trace(Eigen::Index first, std::span<std::int32_t> states) const {
  if (first < 0 || first < frames_ - history_ || Eigen::Index(states.size()) != frames_ - first)
    fail("OnlineViterbi: cannot trace frames {}…{} with {} frames of history after {} frames", first, first + Eigen::Index(states.size()),
         history_, frames_);
  const int n = chain_->states;
  int best = best_state();
  for (Eigen::Index t = frames_ - 1; t >= first; --t) {
    states[std::size_t(t - first)] = best;
    if (t > first) best = back_[std::size_t((t % history_) * n + best)];
  }
}

int best_component(const double* log_joint, int state, int mixtures) noexcept {
  const double* row = log_joint + state * mixtures;
  int best = 0;
  for (int c = 1; c < mixtures; ++c)
    if (row[c] > row[best]) best = c;
  return best;
}

ViterbiPath viterbi(const Chain& chain, int mixtures, ConstRowMatrixRef log_joint) {
  const Eigen::Index t_count = log_joint.rows();
  OnlineViterbi online(chain, mixtures, t_count);
  for (Eigen::Index t = 0; t < t_count; ++t) online.push({log_joint.row(t).data(), std::size_t(log_joint.cols())});
  ViterbiPath path;
  path.states.resize(std::size_t(t_count));
  path.components.resize(std::size_t(t_count));
  path.log_probability = online.best_log_probability();
  online.trace(0, path.states);
  for (Eigen::Index t = 0; t < t_count; ++t)
    path.components[std::size_t(t)] = best_component(log_joint.row(t).data(), path.states[std::size_t(t)], mixtures);
  return path;
}

namespace reference {

ForwardBackwardResult forward_backward(const Chain& chain, int mixtures, RowMatrixRef log_joint,
                                       RowMatrixRef state_posteriors, Eigen::Ref<Eigen::MatrixXd> transition_counts) {
  const Eigen::Index t_count = log_joint.rows();
  const int n = chain.states;
  const int m = mixtures;
  const Eigen::MatrixXd log_a = chain.log_transition_rows;
  RowMatrix state_log(t_count, n), log_alpha(t_count, n), log_beta(t_count, n);
  for (Eigen::Index t = 0; t < t_count; ++t)
    for (int j = 0; j < n; ++j)
      state_log(t, j) = kernels::reference::log_sum_exp({log_joint.row(t).data() + j * m, std::size_t(m)});
  std::vector<double> terms(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) log_alpha(0, j) = chain.log_initial(j) + state_log(0, j);
  for (Eigen::Index t = 1; t < t_count; ++t)
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) terms[std::size_t(i)] = log_alpha(t - 1, i) + log_a(i, j);
      log_alpha(t, j) = kernels::reference::log_sum_exp(terms) + state_log(t, j);
    }
  const double log_likelihood =
      kernels::reference::log_sum_exp({log_alpha.row(t_count - 1).data(), std::size_t(n)});
  if (!std::isfinite(log_likelihood)) return {log_likelihood, false};
  log_beta.row(t_count - 1).setZero();
  for (Eigen::Index t = t_count - 2; t >= 0; --t)
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) terms[std::size_t(j)] = log_a(i, j) + state_log(t + 1, j) + log_beta(t + 1, j);
      log_beta(t, i) = kernels::reference::log_sum_exp(terms);
    }
  for (Eigen::Index t = 0; transition_counts.size() > 0 && t + 1 < t_count; ++t)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        transition_counts(i, j) +=
            std::exp(log_alpha(t, i) + log_a(i, j) + state_log(t + 1, j) + log_beta(t + 1, j) - log_likelihood);
  for (Eigen::Index t = 0; t < t_count; ++t)
    for (int j = 0; j < n; ++j) {
      const double gamma = std::exp(log_alpha(t, j) + log_beta(t, j) - log_likelihood);
      state_posteriors(t, j) = gamma;
      for (int c = 0; c < m; ++c) {
        double& l = log_joint(t, j * m + c);
        l = std::isfinite(state_log(t, j)) ? gamma * std::exp(l - state_log(t, j)) : 0.0;
      }
    }
  return {log_likelihood, false};
}

}  // namespace reference
}  // namespace avmap::hmm
