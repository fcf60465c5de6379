#include "avmap/hmm/forward_backward.hpp"

#include "avmap/kernels/error.hpp"

#include "avmap/kernels/simd.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

namespace avmap::hmm {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The scaled recursion of a group of sequences in lock-step (forward_backward.hpp). Lanes are the
// group's sequences sorted by length, longest first, so that at every frame the sequences still
// running are a prefix and each frame's N × N step of all of them is one product with the packed
// transition matrix (kernels::multiply_packed). Every other operation is a sequence's own, on its own
// rows, in the same order whatever the group: a sequence's results do not depend on its company.
struct LockstepRecursion {
  const Chain& chain;
  int mixtures;
  Eigen::Index n, k;
  std::span<GroupSequence> group;
  int lanes = 0;
  std::array<int, kLockstepSequences> order{};      // lane → index in the group
  std::array<Eigen::Index, kLockstepSequences> frames{};
  std::array<bool, kLockstepSequences> failed{};
  std::array<double, kLockstepSequences> log_likelihood{};
  Eigen::Index longest = 0;
  double* emission;  // longest × lanes × N: e_t(j) = Σ_m min(exp(l_t(j, m) − m_t), 1), row (t, lane)
  double* alpha;     // longest × lanes × N: α̂_t, each row summing to one
  ForwardBackwardScratch& scratch;

  LockstepRecursion(const Chain& c, int m, std::span<GroupSequence> g, ForwardBackwardScratch& w)
      : chain(c), mixtures(m), n(c.states), k(Eigen::Index(c.states) * m), group(g), lanes(int(g.size())), scratch(w) {
    if (g.size() > std::size_t(kLockstepSequences)) fail("forward_backward: {} sequences in a lock-step group, at most {}", g.size(), kLockstepSequences);
    for (int b = 0; b < lanes; ++b) order[std::size_t(b)] = b;
    std::stable_sort(order.begin(), order.begin() + lanes, [&](int x, int y) { return g[std::size_t(x)].frames > g[std::size_t(y)].frames; });
    for (int b = 0; b < lanes; ++b) frames[std::size_t(b)] = sequence(b).frames;
    longest = lanes > 0 ? frames[0] : 0;
    const std::size_t size = std::size_t(std::max<Eigen::Index>(longest, 1) * lanes * n);
    emission = w.emission.reserve(size);
    alpha = w.alpha.reserve(size);
  }

  GroupSequence& sequence(int lane) const { return group[std::size_t(order[std::size_t(lane)])]; }
  // The lanes whose sequences have more than t frames: [0, running(t)).
  int running(Eigen::Index t) const {
    int r = 0;
    while (r < lanes && frames[std::size_t(r)] > t) ++r;
    return r;
  }
  double* row(double* base, Eigen::Index t, int lane) const { return base + (t * lanes + lane) * n; }
  double* log_joint(int lane, Eigen::Index t) const {
    const GroupSequence& s = sequence(lane);
    return s.log_joint + t * s.log_joint_stride;
  }

  // The forward pass. On return each log_joint row holds exp(l_t(k) − m_t) (≤ 1).
  void forward() {
    double* predicted = scratch.predicted.reserve(std::size_t(lanes * n));
    for (Eigen::Index t = 0; t < longest; ++t) {
      const int active = running(t);
      if (t == 0)
        for (int b = 0; b < active; ++b) std::copy(chain.initial.data(), chain.initial.data() + n, predicted + b * n);
      else
        kernels::multiply_packed(row(alpha, t - 1, 0), std::size_t(n), std::size_t(active), std::size_t(n), chain.packed_transition.data(),
                                 std::size_t(n), predicted, std::size_t(n), false);
      std::array<double, kLockstepSequences> shift{};
      for (int b = 0; b < active; ++b) {
        if (failed[std::size_t(b)]) continue;
        const double* p = predicted + b * n;
        double* l = log_joint(b, t);
        // Shift by the largest log-joint among the states reachable at t, so that a reachable state
        // always keeps a representable emission.
        bool all_reachable = true;
        for (Eigen::Index j = 0; j < n; ++j) all_reachable &= p[j] > 0.0;
        double m_t = -kInf;
        if (all_reachable) {
          m_t = kernels::max({l, std::size_t(k)});
        } else {
          for (Eigen::Index j = 0; j < n; ++j) {
            if (!(p[j] > 0.0)) continue;
            const double best = mixtures == 1 ? l[j] : kernels::max({l + j * mixtures, std::size_t(mixtures)});
            m_t = std::max(m_t, best);
          }
        }
        if (!std::isfinite(m_t)) {
          failed[std::size_t(b)] = true;
          continue;
        }
        shift[std::size_t(b)] = m_t;
        // Unreachable states may exceed the shift; their mass is multiplied by zero below, and clamping
        // at one keeps the backward pass finite.
        double* e = row(emission, t, b);
        if (mixtures == 1) {
          kernels::exp_shifted({l, std::size_t(k)}, m_t, {l, std::size_t(k)});
          for (Eigen::Index c = 0; c < k; ++c) e[c] = l[c] = std::min(l[c], 1.0);
        } else {
          kernels::clamped_exp_sums({l, std::size_t(k)}, m_t, std::size_t(mixtures), {l, std::size_t(k)}, {e, std::size_t(n)});
        }
      }
      // α_t = predicted ∘ e_t, normalised (a failed lane's rows are computed and ignored).
      double* a = row(alpha, t, 0);
      const double* e = row(emission, t, 0);
      for (Eigen::Index i = 0; i < active * n; ++i) a[i] = predicted[i] * e[i];
      for (int b = 0; b < active; ++b) {
        if (failed[std::size_t(b)]) continue;
        const double sum = kernels::sum({a + b * n, std::size_t(n)});
        if (!(sum > 0.0) || !std::isfinite(sum)) {
          failed[std::size_t(b)] = true;
          continue;
        }
        const double inverse = 1.0 / sum;
        for (Eigen::Index j = 0; j < n; ++j) a[b * n + j] *= inverse;
        log_likelihood[std::size_t(b)] += shift[std::size_t(b)] + std::log(sum);
      }
    }
  }

  // The backward pass and the posteriors (after forward()).
  void backward() {
    const bool counting = std::any_of(group.begin(), group.end(), [](const GroupSequence& s) { return s.transition_counts != nullptr; });
    const std::size_t size = std::size_t(std::max<Eigen::Index>(longest, 1) * lanes * n);
    // Row (t, lane) of next_mass: u_{t+1} = e_{t+1} ∘ β̂_{t+1}; of scaled_alpha: α̂_t / z_t, where
    // z_t = Σ_ij α̂_t(i) a_ij u_{t+1}(j) normalises ξ_t.
    double* next_mass = scratch.next_mass.reserve(size);
    double* scaled_alpha = counting ? scratch.scaled_alpha.reserve(size) : nullptr;
    double* beta = scratch.beta.reserve(std::size_t(lanes * n));  // β̂_{t+1}, then β̂_t, per lane
    double* raw = scratch.backward_product.reserve(std::size_t(lanes * n));
    double* gamma = scratch.gamma.reserve(std::size_t(lanes * n));
    for (Eigen::Index t = longest - 1; t >= 0; --t) {
      const int recursing = running(t + 1), active = running(t);
      // The lanes' rows side by side: row (t, b) of alpha, next_mass and scaled_alpha at b·N from row (t, 0).
      const double* a = row(alpha, t, 0);
      double* u = row(next_mass, t, 0);
      const double* e_next = row(emission, t + 1, 0);
      for (Eigen::Index i = 0; i < recursing * n; ++i) u[i] = e_next[i] * beta[i];
      if (recursing > 0)
        kernels::multiply_packed(u, std::size_t(n), std::size_t(recursing), std::size_t(n), chain.packed_transition_transposed.data(),
                                 std::size_t(n), raw, std::size_t(n), false);
      for (int b = 0; b < recursing; ++b) {
        if (failed[std::size_t(b)]) continue;
        const double z = kernels::dot({a + b * n, std::size_t(n)}, {raw + b * n, std::size_t(n)});
        const double r_sum = kernels::sum({raw + b * n, std::size_t(n)});
        if (!(z > 0.0) || !(r_sum > 0.0) || !std::isfinite(z)) {
          failed[std::size_t(b)] = true;
          continue;
        }
        if (counting) {
          const double inverse = 1.0 / z;
          double* sa = row(scaled_alpha, t, b);
          for (Eigen::Index i = 0; i < n; ++i) sa[i] = a[b * n + i] * inverse;
        }
        const double inverse = 1.0 / r_sum;
        for (Eigen::Index i = 0; i < n; ++i) beta[b * n + i] = raw[b * n + i] * inverse;
      }
      std::fill(beta + recursing * n, beta + active * n, 1.0 / double(n));
      // Posteriors: γ_t(j) ∝ α̂_t(j) β̂_t(j); γ_t(j, m) = γ_t(j) e_t(j, m) / e_t(j).
      for (Eigen::Index i = 0; i < active * n; ++i) gamma[i] = a[i] * beta[i];
      for (int b = 0; b < active; ++b) {
        if (failed[std::size_t(b)]) continue;
        double* g = gamma + b * n;
        const double total = kernels::sum({g, std::size_t(n)});
        if (!(total > 0.0)) {
          failed[std::size_t(b)] = true;
          continue;
        }
        const double inverse = 1.0 / total;
        for (Eigen::Index j = 0; j < n; ++j) g[j] *= inverse;
        GroupSequence& s = sequence(b);
        if (s.state_posteriors) std::copy(g, g + n, s.state_posteriors + t * s.state_posteriors_stride);
        if (s.initial && t == 0) std::copy(g, g + n, s.initial);
        double* l = log_joint(b, t);
        if (mixtures == 1) {
          std::copy(g, g + n, l);
          continue;
        }
        const double* e = row(emission, t, b);
        for (Eigen::Index j = 0; j < n; ++j) {
          const double scale = e[j] > 0.0 ? g[j] / e[j] : 0.0;
          for (int c = 0; c < mixtures; ++c) l[j * mixtures + c] *= scale;
        }
      }
    }
    if (counting) count_transitions(next_mass, scaled_alpha);
  }

  // Σ_t ξ_t(i, j) = a_ij Σ_t (α̂_t(i) / z_t) u_{t+1}(j), per sequence one product over its frames in order.
  void count_transitions(const double* next_mass, const double* scaled_alpha) {
    double* product = scratch.counts.reserve(std::size_t(n * n));
    for (int b = 0; b < lanes; ++b) {
      GroupSequence& s = sequence(b);
      const Eigen::Index steps = frames[std::size_t(b)] - 1;
      if (failed[std::size_t(b)] || s.transition_counts == nullptr || steps < 1) continue;
      const std::size_t stride = std::size_t(lanes * n);
      double* packed = scratch.packed_next_mass.reserve(kernels::packed_size(std::size_t(steps), std::size_t(n)));
      kernels::pack_panels(next_mass + b * n, stride, std::size_t(steps), std::size_t(n), packed);
      std::uint32_t* frames_in_order = scratch.frame_order.reserve(std::size_t(steps));
      for (Eigen::Index t = 0; t < steps; ++t) frames_in_order[t] = std::uint32_t(t);
      kernels::multiply_packed_selected(scaled_alpha + b * n, stride, std::size_t(n), {frames_in_order, std::size_t(steps)}, packed,
                                        std::size_t(steps), std::size_t(n), product, std::size_t(n), false);
      Eigen::Map<Eigen::MatrixXd> counts(s.transition_counts, n, n);
      for (Eigen::Index i = 0; i < n; ++i)
        for (Eigen::Index j = 0; j < n; ++j) counts(i, j) += chain.transition(i, j) * product[i * n + j];
    }
  }

  void report() {
    for (int b = 0; b < lanes; ++b)
      sequence(b).result = failed[std::size_t(b)] ? ForwardBackwardResult{-kInf, true} : ForwardBackwardResult{log_likelihood[std::size_t(b)], false};
  }
};

GroupSequence one_sequence(RowMatrixRef log_joint, RowMatrixRef state_posteriors, Eigen::Ref<Eigen::MatrixXd> transition_counts) {
  GroupSequence s = GroupSequence::of(log_joint);
  if (state_posteriors.size() > 0) {
    s.state_posteriors = state_posteriors.data();
    s.state_posteriors_stride = state_posteriors.outerStride();
  }
  if (transition_counts.size() > 0) {
    if (transition_counts.outerStride() != transition_counts.rows()) fail("forward_backward: transition counts with a gap between columns");
    s.transition_counts = transition_counts.data();
  }
  return s;
}

}  // namespace

Chain make_chain(const GmmHmm& model) {
  Chain c;
  c.states = model.states;
  c.log_initial = model.log_initial;
  c.initial = exp_exact(model.log_initial);
  c.transition = exp_exact(model.log_transition);
  c.log_transition_rows = model.log_transition;
  const RowMatrix rows = c.transition, columns = c.transition.transpose();
  const std::size_t n = std::size_t(c.states);
  c.packed_transition.resize(kernels::packed_size(n, n));
  c.packed_transition_transposed.resize(kernels::packed_size(n, n));
  kernels::pack_panels(rows.data(), n, n, n, c.packed_transition.data());
  kernels::pack_panels(columns.data(), n, n, n, c.packed_transition_transposed.data());
  return c;
}

void forward_backward(const Chain& chain, int mixtures, std::span<GroupSequence> group, ForwardBackwardScratch& scratch) {
  LockstepRecursion recursion(chain, mixtures, group, scratch);
  recursion.forward();
  recursion.backward();
  recursion.report();
}

void forward_log_likelihood(const Chain& chain, int mixtures, std::span<GroupSequence> group, ForwardBackwardScratch& scratch) {
  LockstepRecursion recursion(chain, mixtures, group, scratch);
  recursion.forward();
  recursion.report();
}

ForwardBackwardResult forward_log_likelihood(const Chain& chain, int mixtures, RowMatrixRef log_joint,
                                             ForwardBackwardScratch& scratch) {
  GroupSequence s = GroupSequence::of(log_joint);
  forward_log_likelihood(chain, mixtures, std::span<GroupSequence>(&s, 1), scratch);
  return s.result;
}

ForwardBackwardResult forward_backward(const Chain& chain, int mixtures, RowMatrixRef log_joint,
                                       RowMatrixRef state_posteriors, Eigen::Ref<Eigen::MatrixXd> transition_counts,
                                       ForwardBackwardScratch& scratch) {
  GroupSequence s = one_sequence(log_joint, state_posteriors, transition_counts);
  forward_backward(chain, mixtures, std::span<GroupSequence>(&s, 1), scratch);
  return s.result;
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

std::vector<ViterbiPath> viterbi_group(const Chain& chain, int mixtures, std::span<const RowMatrix> log_joints) {
  const int n = chain.states;
  const std::size_t count = log_joints.size();
  for (const RowMatrix& l : log_joints)
    if (l.cols() != Eigen::Index(n) * mixtures)
      fail("viterbi: {} log-joints per frame for {} states of {} mixtures", l.cols(), n, mixtures);
  // Longest first, so that the sequences still running at a frame are a prefix (ties in the given order).
  std::vector<std::size_t> order(count);
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return log_joints[a].rows() > log_joints[b].rows(); });
  RowMatrix delta(Eigen::Index(count), n), next(Eigen::Index(count), n), state_log(Eigen::Index(count), n);
  std::vector<std::vector<std::int32_t>> back(count);
  std::vector<std::int32_t> step(count * std::size_t(n));
  for (std::size_t b = 0; b < count; ++b) back[b].resize(std::size_t(log_joints[order[b]].rows()) * std::size_t(n));
  const Eigen::Index longest = count > 0 ? log_joints[order[0]].rows() : 0;
  std::size_t active = count;
  for (Eigen::Index t = 0; t < longest; ++t) {
    while (active > 0 && log_joints[order[active - 1]].rows() <= t) --active;
    for (std::size_t b = 0; b < active; ++b) {
      const double* row = log_joints[order[b]].row(t).data();
      if (mixtures == 1) std::copy(row, row + n, state_log.row(Eigen::Index(b)).data());
      else kernels::log_sum_exp_segments({row, std::size_t(n) * std::size_t(mixtures)}, std::size_t(mixtures),
                                         {state_log.row(Eigen::Index(b)).data(), std::size_t(n)});
    }
    const auto rows = Eigen::Index(active);
    if (t == 0) {
      delta.topRows(rows) = state_log.topRows(rows).rowwise() + chain.log_initial.transpose();
      continue;
    }
    kernels::max_plus_rows(delta.data(), std::size_t(n), active, chain.log_transition_rows.data(), std::size_t(n), next.data(),
                           step.data(), std::size_t(n));
    for (std::size_t b = 0; b < active; ++b)
      std::copy_n(step.data() + b * std::size_t(n), n, back[b].data() + std::size_t(t) * std::size_t(n));
    delta.topRows(rows) = next.topRows(rows) + state_log.topRows(rows);
  }
  std::vector<ViterbiPath> paths(count);
  for (std::size_t b = 0; b < count; ++b) {
    const RowMatrix& log_joint = log_joints[order[b]];
    const Eigen::Index t_count = log_joint.rows();
    ViterbiPath& path = paths[order[b]];
    path.states.resize(std::size_t(t_count));
    path.components.resize(std::size_t(t_count));
    if (t_count == 0) continue;
    int best = 0;
    for (int j = 1; j < n; ++j)
      if (delta(Eigen::Index(b), j) > delta(Eigen::Index(b), best)) best = j;
    path.log_probability = delta(Eigen::Index(b), best);
    for (Eigen::Index t = t_count - 1; t >= 0; --t) {
      path.states[std::size_t(t)] = best;
      if (t > 0) best = back[b][std::size_t(t) * std::size_t(n) + std::size_t(best)];
    }
    for (Eigen::Index t = 0; t < t_count; ++t)
      path.components[std::size_t(t)] = best_component(log_joint.row(t).data(), path.states[std::size_t(t)], mixtures);
  }
  return paths;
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
