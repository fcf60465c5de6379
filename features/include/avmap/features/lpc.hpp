// Linear prediction and line spectral frequencies (SPEC §2.1).
//
// LPC: the all-pole model H(z) = G / A(z), A(z) = 1 + Σ_{i=1}^{p} a_i z^{−i}
// (SPTK's `lpc` convention), from the autocorrelation method and the
// Levinson-Durbin recursion (Makhoul 1975, "Linear prediction: a tutorial
// review", eqs. 38–40). LSF: the angles in (0, π) of the unit-circle roots of
// P(z) = A(z) + z^{−(p+1)} A(1/z) and Q(z) = A(z) − z^{−(p+1)} A(1/z)
// (Itakura 1975; root search on the cosine series after removing the trivial
// roots at z = ±1, Kabal & Ramachandran 1986), in ascending order.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <span>

namespace avmap::features {

// r_k = Σ_n x[n] x[n+k], k = 0…order.
void autocorrelation(std::span<const double> x, std::span<double> r) noexcept;

// a_1…a_p from r_0…r_p (a.size() == p, r.size() == p + 1); returns the
// prediction-error power E_p = r_0 Π (1 − k_i²). r_0 = 0 (silence) gives
// a = 0 and 0. Returns a negative value if the recursion becomes unstable
// (|k_i| ≥ 1, r not positive definite); a is then the last stable order's,
// zero-padded.
double levinson_durbin(std::span<const double> r, std::span<double> a) noexcept;

// Per frame (rows of `frames`): a_1…a_p into lpc (frames × p) and the gain
// G = √E_p into gain (frames), as SPTK's `lpc` outputs K, a_1…a_p.
void linear_prediction(ConstRowMatrixRef frames, int order, RowMatrixRef lpc, Eigen::Ref<Eigen::VectorXd> gain);

// LSFs (radians, ascending, in (0, π)) of A(z) with coefficients a_1…a_p.
// Returns false if fewer than p roots were found (A not minimum phase).
bool line_spectral_frequencies(std::span<const double> a, std::span<double> lsf);

// The inverse: a_1…a_p from p ascending LSFs.
void lsf_to_lpc(std::span<const double> lsf, std::span<double> a);

}  // namespace avmap::features
