// HMMI's and the MLPG mappers' EM at synthesis (hmmi_em.hpp).
#include "hmmi_em.hpp"

#include "delta_trajectory.hpp"

#include "avmap/kernels/error.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <type_traits>
#include <utility>

namespace avmap::hmm::detail {
namespace {

// Eigen's size for a dimension passed as a compile-time constant (JointPrecisions::with_observed_dim), else Dynamic.
template <class Dim>
inline constexpr int fixed_size = Eigen::Dynamic;
template <int N>
inline constexpr int fixed_size<std::integral_constant<int, N>> = N;

}  // namespace

RowMatrix HmmiEm::m_step(const RowMatrix& gamma, const JointPrecisions::Sentence& s, JointScratch& w, RowMatrix* next) const {
  joint_.weighted_precisions(gamma, w);
  RowMatrix out(gamma.rows(), joint_.observed_dim());
  if (next) next->resize(gamma.rows(), joint_.components());
  joint_.with_observed_dim([&](auto kv) {
    constexpr int n = fixed_size<decltype(kv)>;  // 4×4 systems in registers, not on the heap
    const int dim = int(kv);
    Eigen::Matrix<double, n, n> m(dim, dim);
    Eigen::Matrix<double, n, 1> b(dim);
    Eigen::LLT<Eigen::Matrix<double, n, n>> llt(dim);
    for (Eigen::Index t = 0; t < gamma.rows(); ++t) {
      joint_.frame_sums(kv, gamma, s, w, t, m, b.data());
      llt.compute(m);
      if (llt.info() != Eigen::Success) fail("HMMI M-step: the visual precision of frame {} is not positive definite", t);
      llt.solveInPlace(b);
      std::copy(b.data(), b.data() + dim, out.row(t).data());
      if (next) joint_.linear_part(kv, s.cross.row(t).data(), s.base.row(t).data(), out.row(t).data(), next->row(t).data());
    }
  });
  return out;
}

HmmiResult HmmiEm::refine(const JointPrecisions::Sentence& s, RowMatrix start, const HmmiOptions& options, const SynthesisWindow& window) const {
  const Chain& chain = window.chain ? *window.chain : joint_.chain();
  if (start.rows() != s.base.rows() || start.cols() != joint_.observed_dim())
    fail("hmmi_refine: start is {}×{}, expected {}×{}", start.rows(), start.cols(), s.base.rows(), joint_.observed_dim());
  JointScratch w;
  // γ of the current estimate and of the next, swapped: no buffer of an iteration is allocated twice.
  RowMatrix gamma, next_gamma;
  const double first = joint_.e_step(s, start, gamma, w, chain);
  return run_em(std::move(start), first, options, [&](const RowMatrix&) {
    // The M-step also writes the next E-step's linear part, frame by frame.
    RowMatrix next = m_step(gamma, s, w, &next_gamma);
    const double current = joint_.e_step(s, next, next_gamma, w, chain, true);
    gamma.swap(next_gamma);
    return std::pair{std::move(next), current};
  });
}

HmmiResult HmmiEm::refine(ConstRowMatrixRef audio, RowMatrix start, const HmmiOptions& options, RowMatrix marginal_log_joint) const {
  if (audio.cols() != joint_.audio_dim()) fail("hmmi_refine: audio has {} dimensions, expected {}", audio.cols(), joint_.audio_dim());
  EmissionScratch w;
  return refine(joint_.sentence(audio, std::move(marginal_log_joint), w), std::move(start), options);
}

MlpgEm::MlpgEm(const JointPrecisions& joint) : joint_(joint) {
  if (joint.observed_dim() % 2 != 0)
    fail("HMMI: a trajectory model's visual part has odd dimension {}, expected [v, Δv]", joint.observed_dim());
}

RowMatrix MlpgEm::trajectory_step(const RowMatrix& gamma, const JointPrecisions::Sentence& s, JointScratch& w,
                                  const Eigen::RowVectorXd* previous) const {
  joint_.weighted_precisions(gamma, w);
  return delta_trajectory(
      visual_dim(), gamma.rows(), previous,
      [&](Eigen::Index t, Eigen::MatrixXd& p, Eigen::VectorXd& rhs) { joint_.frame_sums(joint_.observed_dim(), gamma, s, w, t, p, rhs.data()); },
      "MLPG");
}

RowMatrix MlpgEm::component_trajectory(const JointPrecisions::Sentence& s, std::span<const int> components_per_frame,
                                       const Eigen::RowVectorXd* previous) const {
  const Eigen::Index t_count = s.cross.rows();
  if (Eigen::Index(components_per_frame.size()) != t_count)
    fail("lms-mlpg: {} components for {} frames", components_per_frame.size(), t_count);
  RowMatrix gamma = RowMatrix::Zero(t_count, joint_.components());
  for (Eigen::Index t = 0; t < t_count; ++t) {
    const int k = components_per_frame[std::size_t(t)];
    if (k < 0 || k >= joint_.components()) fail("lms-mlpg: component {} out of range", k);
    gamma(t, k) = 1.0;
  }
  JointScratch w;
  return trajectory_step(gamma, s, w, previous);
}

double MlpgEm::score(const JointPrecisions::Sentence& s, const RowMatrix& trajectory, const Eigen::RowVectorXd* previous, RowMatrix& gamma,
                     JointScratch& w, const Chain& markov) const {
  return joint_.e_step(s, delta_frames(trajectory, previous), gamma, w, markov);
}

HmmiResult MlpgEm::refine(const JointPrecisions::Sentence& s, RowMatrix start, const HmmiOptions& options, const SynthesisWindow& window) const {
  const Chain& chain = window.chain ? *window.chain : joint_.chain();
  if (start.rows() != s.base.rows() || start.cols() != visual_dim())
    fail("hmmi_refine: start is {}×{}, expected {}×{}", start.rows(), start.cols(), s.base.rows(), visual_dim());
  JointScratch w;
  RowMatrix gamma;
  const double first = score(s, start, window.previous, gamma, w, chain);
  return run_em(std::move(start), first, options, [&](const RowMatrix&) {
    RowMatrix next = trajectory_step(gamma, s, w, window.previous);
    const double current = score(s, next, window.previous, gamma, w, chain);
    return std::pair{std::move(next), current};
  });
}

HmmiResult MlpgEm::refine(ConstRowMatrixRef audio, RowMatrix start, const HmmiOptions& options) const {
  EmissionScratch w;
  return refine(joint_.sentence(audio, RowMatrix(), w), std::move(start), options);
}

}  // namespace avmap::hmm::detail
