#include "avmap/features/lpc.hpp"

#include "avmap/kernels/error.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

namespace avmap::features {

void autocorrelation(std::span<const double> x, std::span<double> r) noexcept {
  for (std::size_t k = 0; k < r.size(); ++k) {
    double s = 0.0;
    for (std::size_t n = 0; n + k < x.size(); ++n) s += x[n] * x[n + k];
    r[k] = s;
  }
}

double levinson_durbin(std::span<const double> r, std::span<double> a) noexcept {
  const std::size_t p = a.size();
  for (auto& v : a) v = 0.0;
  if (!(r[0] > 0.0)) return 0.0;
  std::vector<double> previous(p, 0.0);
  double error = r[0];
  for (std::size_t i = 1; i <= p; ++i) {
    double acc = r[i];
    for (std::size_t j = 1; j < i; ++j) acc += a[j - 1] * r[i - j];
    const double k = -acc / error;
    if (!(std::abs(k) < 1.0)) return -1.0;
    previous.assign(a.begin(), a.end());
    for (std::size_t j = 1; j < i; ++j) a[j - 1] = previous[j - 1] + k * previous[i - j - 1];
    a[i - 1] = k;
    error *= 1.0 - k * k;
  }
  return error;
}

void linear_prediction(ConstRowMatrixRef frames, int order, RowMatrixRef lpc, Eigen::Ref<Eigen::VectorXd> gain) {
  if (order < 1) fail("linear_prediction: order must be at least 1, got {}", order);
  if (lpc.rows() != frames.rows() || lpc.cols() != order || gain.size() != frames.rows())
    fail("linear_prediction: output shapes do not match {} frames of order {}", frames.rows(), order);
  std::vector<double> r(std::size_t(order) + 1);
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    autocorrelation({frames.row(t).data(), std::size_t(frames.cols())}, r);
    const double error = levinson_durbin(r, {lpc.row(t).data(), std::size_t(order)});
    gain(t) = error > 0.0 ? std::sqrt(error) : 0.0;
  }
}

namespace {

// Σ-form of a symmetric polynomial s of degree 2n on the unit circle:
// e^{jnω} S(e^{jω}) = s_n + 2 Σ_{k<n} s_k cos((n − k) ω).
double cosine_series(const std::vector<double>& s, double omega) {
  const std::size_t n = (s.size() - 1) / 2;
  // cos(mω) by the Chebyshev recurrence cos((m+1)ω) = 2 cos ω cos(mω) − cos((m−1)ω).
  const double c1 = std::cos(omega);
  double previous = 1.0, current = c1;  // cos(0ω), cos(1ω)
  double g = s[n];
  for (std::size_t m = 1; m <= n; ++m) {
    g += 2.0 * s[n - m] * current;
    const double next = 2.0 * c1 * current - previous;
    previous = current;
    current = next;
  }
  return g;
}

// The root of the cosine series in [lo, hi], where it changes sign, by the Illinois method (false
// position, halving the retained end's value when the same end is kept twice): superlinear, and
// always bracketed; a step that leaves the bracket is a bisection instead.
double bracketed_root(const std::vector<double>& s, double lo, double hi, double glo, double ghi) {
  double root = 0.5 * (lo + hi);
  int kept = 0;  // −1: lo was moved last, +1: hi
  for (int it = 0; it < 100 && hi - lo > 1e-15; ++it) {
    double x = (lo * ghi - hi * glo) / (ghi - glo);
    if (!(x > lo && x < hi)) x = 0.5 * (lo + hi);
    const double g = cosine_series(s, x);
    root = x;
    if (g == 0.0) break;
    if ((g < 0.0) == (glo < 0.0)) {
      lo = x, glo = g;
      if (kept == -1) ghi *= 0.5;
      kept = -1;
    } else {
      hi = x, ghi = g;
      if (kept == 1) glo *= 0.5;
      kept = 1;
    }
  }
  return root;
}

// Roots in (0, π) of the cosine series: sign changes on a grid, each refined in its bracket.
std::vector<double> unit_circle_roots(const std::vector<double>& s, int grid) {
  std::vector<double> roots;
  const double step = std::numbers::pi / grid;
  double x0 = 0.0, g0 = cosine_series(s, 0.0);
  for (int i = 1; i <= grid; ++i) {
    const double x1 = i * step, g1 = cosine_series(s, x1);
    if ((g0 < 0.0) != (g1 < 0.0) && g1 != 0.0) roots.push_back(bracketed_root(s, x0, x1, g0, g1));
    x0 = x1;
    g0 = g1;
  }
  return roots;
}

std::vector<double> multiply_section(const std::vector<double>& poly, double omega) {
  // poly · (1 − 2 cos ω z⁻¹ + z⁻²)
  std::vector<double> out(poly.size() + 2, 0.0);
  const double c = -2.0 * std::cos(omega);
  for (std::size_t i = 0; i < poly.size(); ++i) {
    out[i] += poly[i];
    out[i + 1] += c * poly[i];
    out[i + 2] += poly[i];
  }
  return out;
}

}  // namespace

bool line_spectral_frequencies(std::span<const double> a, std::span<double> lsf) {
  const std::size_t p = a.size();
  std::vector<double> c(p + 2, 0.0);
  c[0] = 1.0;
  for (std::size_t i = 0; i < p; ++i) c[i + 1] = a[i];
  std::vector<double> sum(p + 2), difference(p + 2);
  for (std::size_t k = 0; k <= p + 1; ++k) {
    sum[k] = c[k] + c[p + 1 - k];
    difference[k] = c[k] - c[p + 1 - k];
  }
  // Remove the trivial roots: z = −1 from P and z = +1 from Q (p even), or
  // z = ±1 from Q (p odd).
  std::vector<double> ps, qs;
  if (p % 2 == 0) {
    ps.resize(p + 1);
    qs.resize(p + 1);
    ps[0] = sum[0];
    qs[0] = difference[0];
    for (std::size_t k = 1; k <= p; ++k) {
      ps[k] = sum[k] - ps[k - 1];
      qs[k] = difference[k] + qs[k - 1];
    }
  } else {
    ps = sum;
    qs.resize(p);
    for (std::size_t k = 0; k < p; ++k) qs[k] = difference[k] + (k >= 2 ? qs[k - 2] : 0.0);
  }
  for (int grid : {256, 4096, 65536}) {
    std::vector<double> roots = unit_circle_roots(ps, grid);
    const std::vector<double> q_roots = qs.size() > 1 ? unit_circle_roots(qs, grid) : std::vector<double>{};
    roots.insert(roots.end(), q_roots.begin(), q_roots.end());
    if (roots.size() == p) {
      std::sort(roots.begin(), roots.end());
      std::copy(roots.begin(), roots.end(), lsf.begin());
      return true;
    }
  }
  return false;
}

void lsf_to_lpc(std::span<const double> lsf, std::span<double> a) {
  const std::size_t p = lsf.size();
  // Ascending LSFs alternate between P (first) and Q.
  std::vector<double> pp = {1.0}, qq = {1.0};
  for (std::size_t i = 0; i < p; ++i) (i % 2 == 0 ? pp : qq) = multiply_section(i % 2 == 0 ? pp : qq, lsf[i]);
  // Restore the trivial roots.
  std::vector<double> full_p(p + 2, 0.0), full_q(p + 2, 0.0);
  if (p % 2 == 0) {
    for (std::size_t i = 0; i < pp.size(); ++i) full_p[i] += pp[i], full_p[i + 1] += pp[i];   // · (1 + z⁻¹)
    for (std::size_t i = 0; i < qq.size(); ++i) full_q[i] += qq[i], full_q[i + 1] -= qq[i];   // · (1 − z⁻¹)
  } else {
    for (std::size_t i = 0; i < pp.size(); ++i) full_p[i] += pp[i];
    for (std::size_t i = 0; i < qq.size(); ++i) full_q[i] += qq[i], full_q[i + 2] -= qq[i];   // · (1 − z⁻²)
  }
  for (std::size_t i = 0; i < p; ++i) a[i] = 0.5 * (full_p[i + 1] + full_q[i + 1]);
}

}  // namespace avmap::features
