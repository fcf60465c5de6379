// A joint model on [a; y] in the form that HMMI's EM over y uses (HmmiEm on
// y = v, MlpgEm on y = [v; Δv] = W v). With x = a − μ^a_k, u = y − μ^y_k, the
// joint precision P_k = U_k⁻¹ and c = P^ya_k x,
//   log N([a; y]; μ_k, U_k) = log N(a; μ^a_k, U^aa_k) + ½ log(|U^aa_k| |U^yy_k| / |U_k|) − ½ cᵀ (P^yy_k)⁻¹ c
//                             − ½ n log 2π − ½ log|U^yy_k| − cᵀ u − ½ uᵀ P^yy_k u
// (n = dim y; P^aa = (U^aa)⁻¹ + P^ay (P^yy)⁻¹ P^ya and |U| = |U^yy| |U^aa − U^ay (U^yy)⁻¹ U^ya|). The
// first term is the audio marginal's density, which LMS-HMM's Viterbi pass has already computed;
// everything but the last two terms is computed once per sentence (Sentence), so an E-step costs
// T·K·n², not T·K·(D + n)². Private to hmm/.
#pragma once

#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/hmm/model.hpp"

#include <algorithm>
#include <type_traits>
#include <vector>

namespace avmap::hmm::detail {

// Buffers of one EM over y, kept across its iterations.
struct JointScratch {
  ForwardBackwardScratch forward_backward;
  RowMatrix states;    // T×N state posteriors
  RowMatrix matrices;  // T × (packed + n): Σ_k γ P^yy_k (packed) and Σ_k γ P^yy_k μ^y_k per frame
  RowMatrix features;  // T × (packed + n): [y_i y_j (i ≤ j), y]
  Eigen::MatrixXd no_counts;  // 0×0: forward_backward skips the transition counts, which the EM does not use
};

class JointPrecisions {
 public:
  // `joint` on [a; y], a of dimension d.
  JointPrecisions(const GmmHmm& joint, int d);

  int audio_dim() const noexcept { return audio_dim_; }
  int observed_dim() const noexcept { return observed_dim_; }  // n = dim y
  int components() const noexcept { return components_; }
  int mixtures() const noexcept { return mixtures_; }
  const Chain& chain() const noexcept { return chain_; }

  // The parts of one sentence's log-joints that do not change with y (T×K): expanding
  // uᵀ P^yy u = yᵀP^yy y − 2 yᵀP^yy μ^y + μ^yᵀP^yy μ^y and cᵀ u = cᵀ y − cᵀ μ^y,
  //   base = [audio marginal's log-joint] + base_constant_k − ½ cᵀ (P^yy_k)⁻¹ c + cᵀ μ^y_k,
  // and the c_tk that the E-step's −c_tkᵀ y_t and the M-steps' right sides take.
  struct Sentence {
    RowMatrix base, cross;
  };
  // `marginal_log_joint`: log c_k + log N(a_t; μ^a_k, U^aa_k) where the caller has it (LMS-HMM's pass), else empty.
  Sentence sentence(ConstRowMatrixRef audio, RowMatrix marginal_log_joint, EmissionScratch& w) const;
  // A sentence with its c_tk only: what the M-steps and lms-mlpg's trajectory take (no E-step).
  Sentence cross_only(ConstRowMatrixRef audio) const { return {RowMatrix(), cross(audio)}; }

  // log_joint(t, k) = log c_k + log N([a_t; y_t]; μ_k, U_k) = base − c_tkᵀ y_t + [y_i y_j, y] · e_weights_k.
  void log_joint(const Sentence& s, const RowMatrix& observed, RowMatrix& out, RowMatrix& features) const;
  void log_joint(const Sentence& s, const RowMatrix& observed, RowMatrix& out) const;

  // The E-step: component posteriors γ (T×K) of [a; y] and log p(a, y | λ) under `markov` (the model's
  // chain, or a stream window's). With `linear_ready`, gamma already holds the linear part of y's
  // log-joints (HMMI's M-step writes it, frame by frame).
  double e_step(const Sentence& s, const RowMatrix& observed, RowMatrix& gamma, JointScratch& w, const Chain& markov,
                bool linear_ready = false) const;

  // w.matrices = gamma · m_weights: each frame's Σ_k γ P^yy_k (packed) and Σ_k γ P^yy_k μ^y_k.
  void weighted_precisions(const RowMatrix& gamma, JointScratch& w) const;

  // The per-frame sums of an M-step, frame t: Σ_k γ P^yy_k (packed, row t of w.matrices, which
  // weighted_precisions has set) unpacked into m, and b_t = Σ_k γ (P^yy_k μ^y_k − c_tk).
  template <class N, class Matrix>
  void frame_sums(N n, const RowMatrix& gamma, const Sentence& s, const JointScratch& w, Eigen::Index t, Matrix& m, double* b) const;

  // Frame t's part of the log-joints that is linear in y_t: out_k = base_tk − c_tkᵀ y_t.
  template <class N>
  void linear_part(N n, const double* c, const double* base, const double* y, double* out) const;

  // Calls f with n as a compile-time constant where it is a common one (the per-frame loops then unroll
  // over it), else as a run-time value.
  template <class F>
  void with_observed_dim(F&& f) const {
    switch (observed_dim_) {
      case 2: return f(std::integral_constant<int, 2>{});
      case 3: return f(std::integral_constant<int, 3>{});
      case 4: return f(std::integral_constant<int, 4>{});
      case 6: return f(std::integral_constant<int, 6>{});
      case 8: return f(std::integral_constant<int, 8>{});
      default: return f(observed_dim_);
    }
  }

 private:
  // Per-frame quantities over the components are stored in blocks of kLanes components, coordinate-major
  // within a block: entry (k, i) of a frame's c_tk (K × n) lies at (k / kLanes)·kLanes·n + i·kLanes +
  // k % kLanes, and the last block is padded with zeros. The per-frame loops then run along the lanes.
  static constexpr int kLanes = 8;
  Eigen::Index at(int k, int i) const noexcept {
    return Eigen::Index(k / kLanes) * kLanes * observed_dim_ + Eigen::Index(i) * kLanes + k % kLanes;
  }
  int packed() const noexcept { return observed_dim_ * (observed_dim_ + 1) / 2; }

  // c_tk = P^ya_k (a_t − μ^a_k) for every frame and component: T × (blocks·kLanes·n), a frame per row,
  // blocked (12 KiB a frame at K = 384, n = 4).
  RowMatrix cross(ConstRowMatrixRef audio) const;
  // base += −½ cᵀ (P^yy)⁻¹ c + cᵀ μ^y + base_constant for one frame.
  template <class N>
  void add_constant_part(N n, const double* c, double* base) const;
  // b_i −= Σ_k g_k c_ki over the K components of a frame.
  template <class N>
  void subtract_weighted_cross(N n, const double* g, const double* c, double* b) const;
  // out += [y_i y_j (i ≤ j), y] · e_weights: the quadratic part, one T × (packed + n) × K product.
  void add_quadratic_part(const RowMatrix& observed, RowMatrix& out, RowMatrix& features) const;

  int audio_dim_ = 0, observed_dim_ = 0, components_ = 0, mixtures_ = 1;
  int blocks_ = 0;
  // The products of an iteration, over the n(n+1)/2 distinct entries of the symmetric P^yy_k (packed: i ≤ j):
  //   e_weights (packed + n) × K: −½ P^yy_ii, −P^yy_ij (i < j); P^yy_k μ^y_k
  //   m_weights K × (packed + n): P^yy_ij (i ≤ j); P^yy_k μ^y_k
  // each packed once for kernels::multiply_packed.
  std::vector<double> e_packed_, m_packed_;
  Eigen::MatrixXd stacked_ya_;     // D × (blocks·kLanes·n), blocked: (P^ya_k)ᵀ's column i at entry (k, i)
  Eigen::RowVectorXd ya_means_;    // blocks·kLanes·n, blocked: P^ya_k μ^a_k
  Eigen::VectorXd observed_means_; // blocks·kLanes·n, blocked: μ^y_k
  Eigen::VectorXd inverse_yy_;     // blocks × n × n × kLanes: (P^yy_k)⁻¹ (i, j) at [k / kLanes][i][j][k % kLanes]
  // K: ½ log(|U^aa_k| |U^yy_k| / |U_k|) − ½ n log 2π − ½ log|U^yy_k| − ½ μ^y_kᵀ P^yy_k μ^y_k (sentence's base)
  Eigen::RowVectorXd base_constant_;
  Emissions audio_marginal_;       // log c_k + log N(a; μ^a_k, U^aa_k)
  Chain chain_;
};

// The per-frame loops, a block of kLanes components at a time; `lanes` (≤ kLanes) are the block's
// components, the rest padding.

template <class N>
void JointPrecisions::add_constant_part(N kv, const double* c, double* base) const {
  const int n = int(kv);
  for (int b = 0; b < blocks_; ++b, c += kLanes * n) {
    const double* inverse = inverse_yy_.data() + Eigen::Index(b) * n * n * kLanes;
    const double* mean = observed_means_.data() + Eigen::Index(b) * n * kLanes;
    double value[kLanes] = {};
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int l = 0; l < kLanes; ++l) value[l] -= 0.5 * inverse[(i * n + j) * kLanes + l] * c[i * kLanes + l] * c[j * kLanes + l];
    for (int i = 0; i < n; ++i)
      for (int l = 0; l < kLanes; ++l) value[l] += c[i * kLanes + l] * mean[i * kLanes + l];
    const int lanes = std::min(kLanes, components_ - b * kLanes);
    for (int l = 0; l < lanes; ++l) base[b * kLanes + l] += value[l] + base_constant_(b * kLanes + l);
  }
}

template <class N>
void JointPrecisions::linear_part(N kv, const double* c, const double* base, const double* y, double* out) const {
  const int n = int(kv);
  for (int b = 0; b < blocks_; ++b, c += kLanes * n) {
    double dot[kLanes] = {};
    for (int i = 0; i < n; ++i)
      for (int l = 0; l < kLanes; ++l) dot[l] += c[i * kLanes + l] * y[i];
    const int lanes = std::min(kLanes, components_ - b * kLanes);
    for (int l = 0; l < lanes; ++l) out[b * kLanes + l] = base[b * kLanes + l] - dot[l];
  }
}

template <class N>
void JointPrecisions::subtract_weighted_cross(N kv, const double* g, const double* c, double* b) const {
  const int n = int(kv);
  constexpr int kMax = 16;
  double sums[kMax][kLanes] = {};
  double* spill = n > kMax ? b : nullptr;  // an observed part larger than kMax: summed straight into b
  double padded[kLanes] = {};              // the last block's weights, where it is not full
  for (int l = 0; l < components_ - (blocks_ - 1) * kLanes; ++l) padded[l] = g[(blocks_ - 1) * kLanes + l];
  for (int block = 0; block < blocks_; ++block, c += kLanes * n) {
    const double* weight = (block + 1) * kLanes <= components_ ? g + block * kLanes : padded;
    if (spill) {
      for (int i = 0; i < n; ++i)
        for (int l = 0; l < kLanes; ++l) spill[i] -= weight[l] * c[i * kLanes + l];
      continue;
    }
    for (int i = 0; i < n; ++i)
      for (int l = 0; l < kLanes; ++l) sums[i][l] += weight[l] * c[i * kLanes + l];
  }
  if (spill) return;
  for (int i = 0; i < n; ++i) {
    double total = 0.0;
    for (int l = 0; l < kLanes; ++l) total += sums[i][l];
    b[i] -= total;
  }
}

template <class N, class Matrix>
void JointPrecisions::frame_sums(N n, const RowMatrix& gamma, const Sentence& s, const JointScratch& w, Eigen::Index t, Matrix& m,
                                 double* b) const {
  const double* sums = w.matrices.row(t).data();
  for (int i = 0; i < int(n); ++i)
    for (int j = i; j < int(n); ++j) m(i, j) = m(j, i) = *sums++;
  for (int i = 0; i < int(n); ++i) b[i] = sums[i];
  subtract_weighted_cross(n, gamma.row(t).data(), s.cross.row(t).data(), b);
}

}  // namespace avmap::hmm::detail
