// The Gaussian-mixture HMM (SPEC §1.1; Rabiner 1989 §IV-A).
#pragma once

#include <Eigen/Core>

#include <string>
#include <string_view>
#include <vector>

namespace avmap::hmm {

enum class CovarianceType { full, diagonal };
enum class Topology { ergodic, left_to_right };

std::string_view to_string(CovarianceType type) noexcept;
std::string_view to_string(Topology topology) noexcept;
// Parse "full" | "diag" | "diagonal" and "ergodic" | "left-to-right" | "lr";
// throws avmap::Error naming `who` on anything else.
CovarianceType parse_covariance_type(std::string_view text, std::string_view who);
Topology parse_topology(std::string_view text, std::string_view who);

// N states, M mixture components per state, observation dimension d.
// Component k = j·M + m is mixture m of state j; K = N·M.
// All probabilities are kept as logarithms (−inf for an impossible event).
struct GmmHmm {
  int states = 0;
  int mixtures = 0;
  int dim = 0;
  CovarianceType covariance = CovarianceType::full;
  Topology topology = Topology::ergodic;

  Eigen::VectorXd log_initial;     // N: log π_j
  Eigen::MatrixXd log_transition;  // N×N: (i, j) = log P(q_{t+1} = j | q_t = i)
  Eigen::MatrixXd log_weights;     // N×M: log c_jm
  Eigen::MatrixXd means;           // d×K: column k = μ_k
  std::vector<Eigen::MatrixXd> covariances;  // full: K matrices d×d (empty for diagonal)
  Eigen::MatrixXd variances;                 // diagonal: d×K (empty for full)

  int components() const noexcept { return states * mixtures; }
  // The d×d covariance of component k whatever the type (a diagonal matrix
  // for diagonal models).
  Eigen::MatrixXd covariance_of(int k) const;
  // diag(U_k) for every k, d×K.
  Eigen::MatrixXd component_variances() const;
  // P_k = U_k⁻¹ for every k (full: by Cholesky, symmetrised; diagonal: the inverse variances on the
  // diagonal); a covariance that is not positive definite fails naming `who` and k.
  std::vector<Eigen::MatrixXd> component_precisions(std::string_view who) const;
};

// A model of the given shape with uniform probabilities, zero means and
// identity covariances (π = 1/N; A uniform, or for left-to-right
// self 1/2, next 1/2 and π = [1 0 … 0]).
GmmHmm make_model(int states, int mixtures, int dim, CovarianceType covariance, Topology topology);

// Throws avmap::Error, naming `who`, unless every array has the shape the
// header fields say, every value is finite where it must be (log
// probabilities may be −inf, never NaN or +inf), π and the rows of A and c
// sum to one, and every covariance is symmetric positive definite.
void validate(const GmmHmm& model, std::string_view who);

}  // namespace avmap::hmm
