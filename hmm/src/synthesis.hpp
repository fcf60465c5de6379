// What synthesis computes once from a mapper's HMMs (cross_modal.cpp's batch
// synthesis and streaming.cpp's fixed-lag one share it): the audio model's
// densities and chain, LMS-HMM's regressions and HMMI's form of the joint.
// Private to hmm/.
#pragma once

#include "avmap/hmm/cross_modal.hpp"
#include "avmap/hmm/emissions.hpp"
#include "avmap/hmm/forward_backward.hpp"
#include "avmap/kernels/block_tridiagonal.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"
#include "avmap/kernels/simd.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <type_traits>

#include <tbb/enumerable_thread_specific.h>

namespace avmap::hmm {
namespace detail {

inline void check_audio(const CrossModalHmm& m, ConstRowMatrixRef audio, std::string_view who) {
  if (audio.rows() < 1) fail("{}: the audio sequence is empty", who);
  if (audio.cols() != m.audio_dim) fail("{}: audio has {} dimensions, the model expects {}", who, audio.cols(), m.audio_dim);
  if (!audio.allFinite()) fail("{}: the audio has a non-finite value", who);
}

// Component log-joints of `frames` and, with them, the Viterbi path.
struct Decoded {
  RowMatrix log_joint;
  ViterbiPath path;
};

inline Decoded decode_one(const Emissions& emissions, const Chain& chain, int mixtures, ConstRowMatrixRef frames, EmissionScratch& w) {
  Decoded d;
  d.log_joint.resize(frames.rows(), emissions.components());
  emissions.log_joint(frames, d.log_joint, w);
  d.path = viterbi(chain, mixtures, d.log_joint);
  return d;
}

// The component (state·M + mixture) a Viterbi path takes at each frame.
inline std::vector<int> path_components(const ViterbiPath& path, int mixtures) {
  std::vector<int> k(path.states.size());
  for (std::size_t t = 0; t < k.size(); ++t) k[t] = path.states[t] * mixtures + path.components[t];
  return k;
}

// The maximum-likelihood trajectory under per-frame Gaussians on y_t = [v_t; v_t − v_{t−1}]:
// argmax_v Σ_t (−½ y_tᵀ P_t y_t + y_tᵀ b_t) (b_t = P_t μ_t for N(μ_t, P_t⁻¹)), the block-tridiagonal SPD
// system (Wᵀ P W) v = Wᵀ b in O(T·K³). `frame(t, p, b)` fills frame t's P_t (2K×2K, symmetric) and b_t
// (2K). Without `previous`, Δv_0 = 0 (y_0 = [v_0; 0]); with it, the frame before the first is fixed there
// (a stream's window) and Δv_0 = v_0 − previous. R-HMM (eq. 3) and the MLPG mappers (SPEC §1.5) share it.
template <class Frame>
RowMatrix delta_trajectory(int kv, Eigen::Index t_count, const Eigen::RowVectorXd* previous, Frame&& frame, std::string_view who) {
  if (t_count == 0) fail("{}: no frames", who);
  if (previous && previous->size() != kv) fail("{}: the previous frame has {} values, expected {}", who, previous->size(), kv);
  // o_t = E v_t + F v_{t−1}, E = [I; I], F = [0; −I] (t ≥ 1); o_0 = [I; 0] v_0, or with the frame before
  // fixed at p, o_0 = E v_0 + F p. With P = [A B; Bᵀ C] and b = [g_p; g_d]:
  //   EᵀPE = A + B + Bᵀ + C, FᵀPF = C, EᵀPF = −(B + C), [I; 0]ᵀP[I; 0] = A,
  //   Eᵀb = g_p + g_d, Fᵀb = −g_d, [I; 0]ᵀb = g_p; with p fixed, frame 0 adds (B + C) p to its right side.
  RowMatrix diagonal = RowMatrix::Zero(t_count * kv, kv);
  RowMatrix sub = RowMatrix::Zero(std::max<Eigen::Index>(t_count - 1, 0) * kv, kv);
  RowMatrix rhs = RowMatrix::Zero(t_count, kv);
  Eigen::MatrixXd p(2 * kv, 2 * kv);
  Eigen::VectorXd b(2 * kv);
  for (Eigen::Index t = 0; t < t_count; ++t) {
    frame(t, p, b);
    const auto a = p.topLeftCorner(kv, kv);
    const auto bb = p.topRightCorner(kv, kv);
    const auto c = p.bottomRightCorner(kv, kv);
    const auto gp = b.head(kv);
    const auto gd = b.tail(kv);
    if (t == 0 && !previous) {
      diagonal.topRows(kv) += a;
      rhs.row(0) += gp.transpose();
      continue;
    }
    diagonal.middleRows(t * kv, kv) += a + bb + bb.transpose() + c;
    rhs.row(t) += (gp + gd).transpose();
    if (t == 0) {
      rhs.row(0) += *previous * (bb + c).transpose();
      continue;
    }
    diagonal.middleRows((t - 1) * kv, kv) += c;
    sub.middleRows((t - 1) * kv, kv) = -(bb + c);
    rhs.row(t - 1) -= gd.transpose();
  }
  if (!kernels::solve_block_tridiagonal(diagonal, sub, rhs)) fail("{}: the trajectory system is not positive definite", who);
  return rhs;
}

// y_t = [v_t; v_t − v_{t−1}] (T×2K) with Δv_0 = 0, or v_0 − previous where the frame before is given.
inline RowMatrix delta_frames(ConstRowMatrixRef visual, const Eigen::RowVectorXd* previous) {
  RowMatrix y = with_deltas(visual);
  if (previous) y.row(0).tail(visual.cols()) = visual.row(0) - *previous;
  return y;
}

// LMS-HMM's regressions: per component v̂ = offset_k + R_k a, R_k = U^va (U^aa)⁻¹, offset_k = μ^v − R_k μ^a.
struct LmsRegression {
  int mixtures = 1;
  std::vector<Eigen::MatrixXd> regression;
  Eigen::MatrixXd offsets;

  LmsRegression(const GmmHmm& joint, int d) : mixtures(joint.mixtures), offsets(joint.dim - d, joint.components()) {
    const int kv = joint.dim - d;
    regression.resize(std::size_t(joint.components()));
    for (int k = 0; k < joint.components(); ++k) {
      const Eigen::MatrixXd u = joint.covariance_of(k);
      const Eigen::LLT<Eigen::MatrixXd> aa = kernels::cholesky(u.topLeftCorner(d, d), fmt::format("LMS-HMM: audio covariance of component {}", k));
      regression[std::size_t(k)] = aa.solve(u.topRightCorner(d, kv)).transpose();
      offsets.col(k) = joint.means.col(k).tail(kv) - regression[std::size_t(k)] * joint.means.col(k).head(d);
    }
  }

  // E[v | a, q] from the audio log-joints of the state's components.
  RowMatrix conditional_mean(ConstRowMatrixRef audio, std::span<const int> states, const RowMatrix& audio_log_joint) const {
    const Eigen::Index kv = offsets.rows();
    const int m = mixtures;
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
        v += weights(c) * offsets.col(k);
        v.noalias() += weights(c) * (regression[std::size_t(k)] * a);
      }
      out.row(t) = v.transpose();
    }
    return out;
  }
};

// Eigen's size for a dimension passed as a compile-time constant (HmmiCache::with_visual_dim), else Dynamic.
template <class Dim>
inline constexpr int fixed_size = Eigen::Dynamic;
template <int N>
inline constexpr int fixed_size<std::integral_constant<int, N>> = N;

// HMMI's joint model in the form its EM over v̂ uses. With y = v − μ^v_k, x = a − μ^a_k, the joint
// precision P_k = U_k⁻¹ and c = P^va_k x,
//   log N([a; v]; μ_k, U_k) = log N(a; μ^a_k, U^aa_k) + ½ log(|U^aa_k| |U^vv_k| / |U_k|) − ½ cᵀ (P^vv_k)⁻¹ c
//                             − ½ kv log 2π − ½ log|U^vv_k| − cᵀ y − ½ yᵀ P^vv_k y
// (P^aa = (U^aa)⁻¹ + P^av (P^vv)⁻¹ P^va and |U| = |U^vv| |U^aa − U^av (U^vv)⁻¹ U^va|). The first term is
// the audio marginal's density, which LMS-HMM's Viterbi pass has already computed; everything but the
// last two terms is computed once per sentence, so an EM iteration costs T·K·kv², not T·K·(D + kv)².
// With `trajectory` (the MLPG mappers, SPEC §1.5) the joint is on [a; y], y = [v; Δv]: "visual" below
// is y (kv = 2K), the M-step solves for the whole trajectory v through y = W v, and refine's estimates
// are v (T×K).
struct HmmiCache {
  int audio_dim = 0, visual_dim = 0, components = 0, mixtures = 1;
  bool trajectory = false;
  // Per-frame quantities over the components are stored in blocks of kLanes components, coordinate-major
  // within a block: entry (k, i) of a frame's c_tk (K × kv) lies at (k / kLanes)·kLanes·kv + i·kLanes +
  // k % kLanes, and the last block is padded with zeros. The per-frame loops then run along the lanes.
  static constexpr int kLanes = 8;
  int blocks = 0;
  // The products of an iteration, over the kv(kv+1)/2 distinct entries of the symmetric P^vv_k (packed: i ≤ j):
  //   e_weights (packed + kv) × K: −½ P^vv_ii, −P^vv_ij (i < j); P^vv_k μ^v_k
  //   m_weights K × (packed + kv): P^vv_ij (i ≤ j); P^vv_k μ^v_k
  // each packed once for kernels::multiply_packed.
  std::vector<double> e_packed, m_packed;
  Eigen::MatrixXd stacked_va;      // D × (blocks·kLanes·kv), blocked: (P^va_k)ᵀ's column i at entry (k, i)
  Eigen::RowVectorXd va_means;     // blocks·kLanes·kv, blocked: P^va_k μ^a_k
  Eigen::VectorXd visual_means;    // blocks·kLanes·kv, blocked: μ^v_k
  Eigen::VectorXd inverse_vv;      // blocks × kv × kv × kLanes: (P^vv_k)⁻¹ (i, j) at [k / kLanes][i][j][k % kLanes]
  // K: ½ log(|U^aa_k| |U^vv_k| / |U_k|) − ½ kv log 2π − ½ log|U^vv_k| − ½ μ^v_kᵀ P^vv_k μ^v_k (sentence's base)
  Eigen::RowVectorXd base_constant;
  Emissions audio_marginal;        // log c_k + log N(a; μ^a_k, U^aa_k)
  Chain chain;

  Eigen::Index at(int k, int i) const noexcept {
    return Eigen::Index(k / kLanes) * kLanes * visual_dim + Eigen::Index(i) * kLanes + k % kLanes;
  }

  HmmiCache(const GmmHmm& joint, int d, bool on_deltas = false)
      : audio_dim(d), visual_dim(joint.dim - d), components(joint.components()), mixtures(joint.mixtures), trajectory(on_deltas),
        blocks((joint.components() + kLanes - 1) / kLanes), audio_marginal(marginal(joint, 0, d), DensityForm::automatic, "HMMI: audio model"),
        chain(make_chain(joint)) {
    const int kv = visual_dim;
    if (trajectory && kv % 2 != 0) fail("HMMI: a trajectory model's visual part has odd dimension {}, expected [v, Δv]", kv);
    const Eigen::Index blocked = Eigen::Index(blocks) * kLanes * kv;
    stacked_va.setZero(d, blocked);
    va_means.setZero(blocked);
    visual_means.setZero(blocked);
    inverse_vv.setZero(blocked * kv);
    base_constant.resize(components);
    RowMatrix e_weights(packed() + kv, components), m_weights(components, packed() + kv);
    const auto log_det = [](const Eigen::LLT<Eigen::MatrixXd>& llt) { return 2.0 * llt.matrixLLT().diagonal().array().log().sum(); };
    for (int k = 0; k < components; ++k) {
      const Eigen::MatrixXd u = joint.covariance_of(k);
      const Eigen::LLT<Eigen::MatrixXd> whole = kernels::cholesky(u, fmt::format("HMMI: covariance of component {}", k));
      const Eigen::MatrixXd p = whole.solve(Eigen::MatrixXd::Identity(joint.dim, joint.dim));
      const Eigen::MatrixXd pvv = 0.5 * (p.bottomRightCorner(kv, kv) + p.bottomRightCorner(kv, kv).transpose());
      const Eigen::MatrixXd pva = p.bottomLeftCorner(kv, d);
      const Eigen::MatrixXd inverse = kernels::cholesky(pvv, fmt::format("HMMI: visual precision of component {}", k))
                                          .solve(Eigen::MatrixXd::Identity(kv, kv));
      const Eigen::VectorXd weighted_visual_mean = pvv * joint.means.col(k).tail(kv);  // P^vv_k μ^v_k
      const Eigen::VectorXd va_mean = pva * joint.means.col(k).head(d);
      for (int i = 0; i < kv; ++i) {
        stacked_va.col(at(k, i)) = pva.row(i).transpose();
        va_means(at(k, i)) = va_mean(i);
        visual_means(at(k, i)) = joint.means(d + i, k);
        for (int j = 0; j < kv; ++j)
          inverse_vv((Eigen::Index(k / kLanes) * kv * kv + Eigen::Index(i) * kv + j) * kLanes + k % kLanes) =
              0.5 * (inverse(i, j) + inverse(j, i));
      }
      for (int i = 0, at = 0; i < kv; ++i)
        for (int j = i; j < kv; ++j, ++at) {
          e_weights(at, k) = (i == j ? -0.5 : -1.0) * pvv(i, j);
          m_weights(k, at) = pvv(i, j);
        }
      e_weights.col(k).tail(kv) = weighted_visual_mean;
      m_weights.row(k).tail(kv) = weighted_visual_mean.transpose();
      const double aa = log_det(kernels::cholesky(u.topLeftCorner(d, d), fmt::format("HMMI: audio covariance of component {}", k)));
      const double vv = log_det(kernels::cholesky(u.bottomRightCorner(kv, kv), fmt::format("HMMI: visual covariance of component {}", k)));
      base_constant(k) = 0.5 * (aa + vv - log_det(whole)) - 0.5 * kv * std::log(2.0 * std::numbers::pi) - 0.5 * vv -
                         0.5 * joint.means.col(k).tail(kv).dot(weighted_visual_mean);
    }
    const std::size_t weights = std::size_t(packed() + kv);
    e_packed.resize(kernels::packed_size(weights, std::size_t(components)));
    kernels::pack_panels(e_weights.data(), std::size_t(components), weights, std::size_t(components), e_packed.data());
    m_packed.resize(kernels::packed_size(std::size_t(components), weights));
    kernels::pack_panels(m_weights.data(), weights, std::size_t(components), weights, m_packed.data());
  }

  // w.matrices = gamma · m_weights: each frame's Σ_k γ P^vv_k (packed) and Σ_k γ P^vv_k μ^v_k.
  template <class Scratch>
  void weighted_precisions(const RowMatrix& gamma, Scratch& w) const {
    const Eigen::Index weights = packed() + visual_dim;
    w.matrices.resize(gamma.rows(), weights);
    kernels::multiply_packed(gamma.data(), std::size_t(components), std::size_t(gamma.rows()), std::size_t(components),
                             m_packed.data(), std::size_t(weights), w.matrices.data(), std::size_t(weights), false);
  }

  int packed() const noexcept { return visual_dim * (visual_dim + 1) / 2; }

  // c_tk = P^va_k (a_t − μ^a_k) for every frame and component: T × (blocks·kLanes·kv), a frame per row,
  // blocked (12 KiB a frame at K = 384, kv = 4).
  RowMatrix cross(ConstRowMatrixRef audio) const {
    RowMatrix c(audio.rows(), stacked_va.cols());
    c.noalias() = audio * stacked_va;
    c.rowwise() -= va_means;
    return c;
  }

  // The parts of one sentence's log-joints that do not change with v̂ (T×K): expanding
  // yᵀ P^vv y = vᵀP^vv v − 2 vᵀP^vv μ^v + μ^vᵀP^vv μ^v and cᵀ y = cᵀ v − cᵀ μ^v,
  //   base = [audio marginal's log-joint] + base_constant_k − ½ cᵀ (P^vv_k)⁻¹ c + cᵀ μ^v_k,
  // and the c_tk that the E-step's −c_tkᵀ v̂_t and the M-step's right side take.
  struct Sentence {
    RowMatrix base, cross;
  };
  // A sentence with its c_tk only: what the M-steps and lms-mlpg's trajectory take (no E-step).
  Sentence cross_only(ConstRowMatrixRef audio) const { return {RowMatrix(), cross(audio)}; }
  // `marginal_log_joint`: log c_k + log N(a_t; μ^a_k, U^aa_k) where the caller has it (LMS-HMM's pass), else empty.
  Sentence sentence(ConstRowMatrixRef audio, RowMatrix marginal_log_joint, EmissionScratch& w) const {
    Sentence s;
    if (marginal_log_joint.rows() != audio.rows() || marginal_log_joint.cols() != components) {
      marginal_log_joint.resize(audio.rows(), components);
      audio_marginal.log_joint(audio, marginal_log_joint, w);
    }
    s.cross = cross(audio);
    s.base = std::move(marginal_log_joint);
    with_visual_dim([&](auto kv) {  // base += −½ cᵀ (P^vv)⁻¹ c + cᵀ μ^v + base_constant, frame by frame
      for (Eigen::Index t = 0; t < audio.rows(); ++t) add_constant_part(kv, s.cross.row(t).data(), s.base.row(t).data());
    });
    return s;
  }

  // Frame t's part of the log-joints that is linear in v̂_t: out_k = base_tk − c_tkᵀ v̂_t.
  void linear_part(const Sentence& s, Eigen::Index t, const double* v, double* out) const {
    with_visual_dim([&](auto kv) { linear_part_of(kv, s.cross.row(t).data(), s.base.row(t).data(), v, out); });
  }

  // Calls f with the visual dimension as a compile-time constant where it is a common one (the per-frame
  // loops then unroll over it), else as a run-time value.
  template <class F>
  void with_visual_dim(F&& f) const {
    switch (visual_dim) {
      case 2: return f(std::integral_constant<int, 2>{});
      case 3: return f(std::integral_constant<int, 3>{});
      case 4: return f(std::integral_constant<int, 4>{});
      case 6: return f(std::integral_constant<int, 6>{});
      case 8: return f(std::integral_constant<int, 8>{});
      default: return f(visual_dim);
    }
  }

  // The per-frame loops, a block of kLanes components at a time; `lanes` (≤ kLanes) are the block's
  // components, the rest padding.
  template <class Kv>
  void add_constant_part(Kv kv, const double* c, double* base) const {
    const int n = int(kv);
    for (int b = 0; b < blocks; ++b, c += kLanes * n) {
      const double* inverse = inverse_vv.data() + Eigen::Index(b) * n * n * kLanes;
      const double* mean = visual_means.data() + Eigen::Index(b) * n * kLanes;
      double value[kLanes] = {};
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
          for (int l = 0; l < kLanes; ++l) value[l] -= 0.5 * inverse[(i * n + j) * kLanes + l] * c[i * kLanes + l] * c[j * kLanes + l];
      for (int i = 0; i < n; ++i)
        for (int l = 0; l < kLanes; ++l) value[l] += c[i * kLanes + l] * mean[i * kLanes + l];
      const int lanes = std::min(kLanes, components - b * kLanes);
      for (int l = 0; l < lanes; ++l) base[b * kLanes + l] += value[l] + base_constant(b * kLanes + l);
    }
  }
  template <class Kv>
  void linear_part_of(Kv kv, const double* c, const double* base, const double* v, double* out) const {
    const int n = int(kv);
    for (int b = 0; b < blocks; ++b, c += kLanes * n) {
      double dot[kLanes] = {};
      for (int i = 0; i < n; ++i)
        for (int l = 0; l < kLanes; ++l) dot[l] += c[i * kLanes + l] * v[i];
      const int lanes = std::min(kLanes, components - b * kLanes);
      for (int l = 0; l < lanes; ++l) out[b * kLanes + l] = base[b * kLanes + l] - dot[l];
    }
  }
  // b_i −= Σ_k g_k c_ki over the K components of a frame.
  template <class Kv>
  void subtract_weighted_cross(Kv kv, const double* g, const double* c, double* b) const {
    const int n = int(kv);
    constexpr int kMax = 16;
    double sums[kMax][kLanes] = {};
    double* spill = n > kMax ? b : nullptr;  // a visual part larger than kMax: summed straight into b
    double padded[kLanes] = {};  // the last block's weights, where it is not full
    for (int l = 0; l < components - (blocks - 1) * kLanes; ++l) padded[l] = g[(blocks - 1) * kLanes + l];
    for (int block = 0; block < blocks; ++block, c += kLanes * n) {
      const double* weight = (block + 1) * kLanes <= components ? g + block * kLanes : padded;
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

  // out += [v̂_i v̂_j (i ≤ j), v̂] · e_weights: the quadratic part, one T × (packed + kv) × K product.
  void add_quadratic_part(const RowMatrix& visual, RowMatrix& out, RowMatrix& features) const {
    const int kv = visual_dim;
    features.resize(visual.rows(), packed() + kv);
    for (Eigen::Index t = 0; t < visual.rows(); ++t) {
      const double* v = visual.row(t).data();
      double* f = features.row(t).data();
      for (int i = 0; i < kv; ++i)
        for (int j = i; j < kv; ++j) *f++ = v[i] * v[j];
      for (int i = 0; i < kv; ++i) *f++ = v[i];
    }
    kernels::multiply_packed(features.data(), std::size_t(features.cols()), std::size_t(features.rows()),
                             std::size_t(features.cols()), e_packed.data(), std::size_t(components), out.data(),
                             std::size_t(components), true);
  }

  // log_joint(t, k) = log c_k + log N([a_t; v̂_t]; μ_k, U_k) = base − c_tkᵀ v̂_t + [v̂_i v̂_j, v̂] · e_weights_k.
  void log_joint(const Sentence& s, const RowMatrix& visual, RowMatrix& out, RowMatrix& features) const {
    out.resize(visual.rows(), components);
    for (Eigen::Index t = 0; t < visual.rows(); ++t) linear_part(s, t, visual.row(t).data(), out.row(t).data());
    add_quadratic_part(visual, out, features);
  }
  void log_joint(const Sentence& s, const RowMatrix& visual, RowMatrix& out) const {
    RowMatrix features;
    log_joint(s, visual, out, features);
  }

  // Buffers of one refine, kept across its iterations.
  struct Scratch {
    ForwardBackwardScratch forward_backward;
    RowMatrix states, matrices, features;
    Eigen::MatrixXd no_counts;  // 0×0: forward_backward skips the transition counts, which HMMI does not use
  };

  // E-step: component posteriors γ (T×K) of [a; v̂] and log p(a, v̂ | λ). With `linear_ready`, gamma
  // already holds the linear part of v̂'s log-joints (the M-step's, frame by frame).
  double e_step(const Sentence& s, const RowMatrix& visual, RowMatrix& gamma, Scratch& w, const Chain& markov,
                bool linear_ready = false) const {
    if (linear_ready) add_quadratic_part(visual, gamma, w.features);
    else log_joint(s, visual, gamma, w.features);
    w.states.resize(visual.rows(), markov.states);
    ForwardBackwardResult r = forward_backward(markov, mixtures, gamma, w.states, w.no_counts, w.forward_backward);
    if (r.underflow) {
      log_joint(s, visual, gamma, w.features);
      r = reference::forward_backward(markov, mixtures, gamma, w.states, w.no_counts);
    }
    if (!std::isfinite(r.log_likelihood)) fail("synthesize: the joint model gives the sequence zero likelihood");
    return r.log_likelihood;
  }

  // The per-frame sums of an M-step, frame t: Σ_k γ P^vv_k (packed, row t of w.matrices, which the
  // caller has set to gamma · m_weights) unpacked into m, and b_t = Σ_k γ (P^vv_k μ^v_k − c_tk).
  template <class Kv, class Matrix>
  void frame_sums(Kv kv, const RowMatrix& gamma, const Sentence& s, const Scratch& w, Eigen::Index t, Matrix& m, double* b) const {
    const double* sums = w.matrices.row(t).data();
    for (int i = 0; i < int(kv); ++i)
      for (int j = i; j < int(kv); ++j) m(i, j) = m(j, i) = *sums++;
    for (int i = 0; i < int(kv); ++i) b[i] = sums[i];
    subtract_weighted_cross(kv, gamma.row(t).data(), s.cross.row(t).data(), b);
  }

  // HMMI's M-step, frame by frame: v̂_t = (Σ_k γ P^vv_k)⁻¹ b_t. With `next`, each frame's linear part of
  // the next E-step's log-joints is written there while the frame's c_tk are in cache.
  RowMatrix m_step(const RowMatrix& gamma, const Sentence& s, Scratch& w, RowMatrix* next = nullptr) const {
    weighted_precisions(gamma, w);
    RowMatrix out(gamma.rows(), visual_dim);
    if (next) next->resize(gamma.rows(), components);
    with_visual_dim([&](auto kv) {
      constexpr int n = fixed_size<decltype(kv)>;  // 4×4 systems in registers, not on the heap
      const int dim = int(kv);
      Eigen::Matrix<double, n, n> m(dim, dim);
      Eigen::Matrix<double, n, 1> b(dim);
      Eigen::LLT<Eigen::Matrix<double, n, n>> llt(dim);
      for (Eigen::Index t = 0; t < gamma.rows(); ++t) {
        frame_sums(kv, gamma, s, w, t, m, b.data());
        llt.compute(m);
        if (llt.info() != Eigen::Success) fail("HMMI M-step: the visual precision of frame {} is not positive definite", t);
        llt.solveInPlace(b);
        std::copy(b.data(), b.data() + dim, out.row(t).data());
        if (next) linear_part_of(kv, s.cross.row(t).data(), s.base.row(t).data(), out.row(t).data(), next->row(t).data());
      }
    });
    return out;
  }

  // The MLPG M-step (trajectory models): the v maximising Σ_t Σ_k γ_t(k) log N([a_t; W_t v]; μ_k, U_k),
  // i.e. SPEC §1.5's P̄_t = Σ_k γ D_k⁻¹, b̄_t = Σ_k γ D_k⁻¹ E_tk (D_k⁻¹ = P^yy_k, D_k⁻¹ E_tk = b_t's
  // term) in (Wᵀ P̄ W) v = Wᵀ b̄. A one-hot γ (the Viterbi component) gives lms-mlpg.
  RowMatrix trajectory_step(const RowMatrix& gamma, const Sentence& s, Scratch& w, const Eigen::RowVectorXd* previous) const {
    weighted_precisions(gamma, w);
    return delta_trajectory(
        visual_dim / 2, gamma.rows(), previous,
        [&](Eigen::Index t, Eigen::MatrixXd& p, Eigen::VectorXd& rhs) { frame_sums(visual_dim, gamma, s, w, t, p, rhs.data()); },
        "MLPG");
  }

  // What the E-step scores: v̂ itself, or y = W v for a trajectory model.
  RowMatrix observed(const RowMatrix& estimate, const Eigen::RowVectorXd* previous) const {
    return trajectory ? delta_frames(estimate, previous) : estimate;
  }

  // The E-step on an estimate (v̂, or v of a trajectory model, scored as y = W v).
  double score(const Sentence& s, const RowMatrix& estimate, const Eigen::RowVectorXd* previous, RowMatrix& gamma, Scratch& w,
               const Chain& markov) const {
    return trajectory ? e_step(s, observed(estimate, previous), gamma, w, markov) : e_step(s, estimate, gamma, w, markov);
  }

  // EM over v̂ from `start` (hmmi_refine; for a trajectory model, hmmi-mlpg's EM over v); `marginal_log_joint`
  // as for sentence(). `window_chain`: the chain with another distribution of the first frame's state (a
  // stream's window, whose first frame follows decided ones), else the model's; `previous` (trajectory
  // models): the decided frame before the window.
  HmmiResult refine(ConstRowMatrixRef audio, RowMatrix start, const HmmiOptions& options, RowMatrix marginal_log_joint = {},
                    const Chain* window_chain = nullptr, const Eigen::RowVectorXd* previous = nullptr) const {
    if (audio.cols() != audio_dim) fail("hmmi_refine: audio has {} dimensions, expected {}", audio.cols(), audio_dim);
    EmissionScratch w;
    return refine(sentence(audio, std::move(marginal_log_joint), w), std::move(start), options, window_chain, previous);
  }

  // The same on a sentence already prepared (whose `cross` may also have given the start).
  HmmiResult refine(const Sentence& s, RowMatrix start, const HmmiOptions& options, const Chain* window_chain = nullptr,
                    const Eigen::RowVectorXd* previous = nullptr) const {
    const Chain& c = window_chain ? *window_chain : chain;
    const int estimate_dim = trajectory ? visual_dim / 2 : visual_dim;
    if (start.rows() != s.base.rows() || start.cols() != estimate_dim)
      fail("hmmi_refine: start is {}×{}, expected {}×{}", start.rows(), start.cols(), s.base.rows(), estimate_dim);
    Scratch w;
    HmmiResult result;
    result.visual = std::move(start);
    // γ of the current estimate and of the next, swapped: no buffer of an iteration is allocated twice.
    RowMatrix gamma, next_gamma;
    double last = score(s, result.visual, previous, gamma, w, c);
    result.log_likelihoods.push_back(last);
    for (int it = 1; it <= options.max_iterations; ++it) {
      double current;
      RowMatrix next;
      if (trajectory) {
        next = trajectory_step(gamma, s, w, previous);
        current = score(s, next, previous, next_gamma, w, c);
      } else {  // the M-step also writes the next E-step's linear part, frame by frame
        next = m_step(gamma, s, w, &next_gamma);
        current = e_step(s, next, next_gamma, w, c, true);
      }
      result.visual = std::move(next);
      gamma.swap(next_gamma);
      result.log_likelihoods.push_back(current);
      result.iterations = it;
      // A decrease is never convergence (EM must not lower log p(a, v̂ | λ)); it is counted.
      const double change = (current - last) / std::abs(last);
      if (change < -kLikelihoodSlack) ++result.decreases;
      else if (change <= options.tolerance) {
        result.converged = true;
        break;
      }
      last = current;
    }
    return result;
  }

  // lms-mlpg (trajectory models): the trajectory of the given component at each frame (one-hot γ);
  // `s` needs only its `cross` (cross_only).
  RowMatrix component_trajectory(const Sentence& s, std::span<const int> components_per_frame,
                                 const Eigen::RowVectorXd* previous = nullptr) const {
    const Eigen::Index t_count = s.cross.rows();
    if (Eigen::Index(components_per_frame.size()) != t_count)
      fail("lms-mlpg: {} components for {} frames", components_per_frame.size(), t_count);
    RowMatrix gamma = RowMatrix::Zero(t_count, components);
    for (Eigen::Index t = 0; t < t_count; ++t) {
      const int k = components_per_frame[std::size_t(t)];
      if (k < 0 || k >= components) fail("lms-mlpg: component {} out of range", k);
      gamma(t, k) = 1.0;
    }
    Scratch w;
    return trajectory_step(gamma, s, w, previous);
  }
};

}  // namespace detail

// What synthesis needs of a mapper's HMMs: the audio model's densities and
// chain (R-HMM's remapped model, or the joint's marginal), and for a joint
// model LMS-HMM's regressions and HMMI's form of the joint (so that a prepared
// LMS-HMM mapper also serves as HMMI, which shares its model), or for a joint
// model on [a; v; Δv] the trajectory form that lms-mlpg and hmmi-mlpg share.
struct SynthesisCache {
  std::optional<Emissions> audio;
  Chain audio_chain;
  int audio_mixtures = 1;
  std::optional<detail::LmsRegression> lms;
  std::optional<detail::HmmiCache> hmmi;
  // Scratch of the sentences synthesised with this cache, one per thread (kept between sentences: the
  // densities' buffers are not allocated and zeroed for each).
  mutable tbb::enumerable_thread_specific<EmissionScratch> scratch;

  explicit SynthesisCache(const CrossModalHmm& m) {
    if (m.audio.dim == m.audio_dim && m.audio.states > 0) {
      audio.emplace(m.audio, DensityForm::automatic, "synthesize: audio model");
      audio_chain = make_chain(m.audio);
      audio_mixtures = m.audio.mixtures;
    }
    if (m.joint.states > 0 && m.audio_dim > 0 && m.visual_dim > 0) {
      if (m.joint.dim == m.audio_dim + m.visual_dim) {
        lms.emplace(m.joint, m.audio_dim);
        hmmi.emplace(m.joint, m.audio_dim);
      } else if (m.joint.dim == m.audio_dim + 2 * m.visual_dim) {
        hmmi.emplace(m.joint, m.audio_dim, true);
      }
    }
  }
  bool serves(MappingMethod method) const {
    if (!audio) return false;
    if (method == MappingMethod::rhmm) return true;
    if (is_trajectory(method)) return hmmi && hmmi->trajectory;
    return lms && hmmi;
  }
};

}  // namespace avmap::hmm
