// SIMD kernel bodies, written once over the xsimd architecture. Included
// only by the per-architecture translation units (simd_<target>.cpp), each
// compiled with that target's instruction-set flags.
#pragma once

#include "avmap/kernels/simd.hpp"

#include <xsimd/xsimd.hpp>

#include <cmath>
#include <limits>

namespace avmap::kernels::detail {

template <class Arch>
struct Simd {
  using Batch = xsimd::batch<double, Arch>;
  static constexpr std::size_t kWidth = Batch::size;
  static constexpr double kInf = std::numeric_limits<double>::infinity();

  // Loads the last n < kWidth elements, the rest filled with `fill`, so that
  // tails take the same arithmetic path as full batches.
  static Batch load_tail(const double* x, std::size_t n, double fill) noexcept {
    alignas(64) double buffer[kWidth];
    for (std::size_t i = 0; i < kWidth; ++i) buffer[i] = i < n ? x[i] : fill;
    return Batch::load_aligned(buffer);
  }

  // e^x for every lane. xsimd's exp converts its range-reduced argument to
  // an integer, and for ±inf or NaN that conversion is undefined behaviour
  // (UBSan catches it on targets without a vector double→int64
  // instruction). So the argument is first clamped to [kExpLow, kExpHigh],
  // where e^x is already 0 below (e^−745.2 is under the smallest subnormal)
  // and +inf above (e^709.8 overflows), and NaN lanes are put back after.
  static constexpr double kExpLow = -746.0, kExpHigh = 710.0;
  static Batch exp(const Batch& x) noexcept {
    const auto nan = xsimd::isnan(x);
    const Batch clamped = xsimd::select(nan, Batch(0.0), xsimd::min(xsimd::max(x, Batch(kExpLow)), Batch(kExpHigh)));
    return xsimd::select(nan, x, xsimd::exp(clamped));
  }

  static double max(const double* x, std::size_t n) noexcept {
    Batch best(-kInf);
    std::size_t i = 0;
    for (; i + kWidth <= n; i += kWidth) best = xsimd::max(best, Batch::load_unaligned(x + i));
    if (i < n) best = xsimd::max(best, load_tail(x + i, n - i, -kInf));
    alignas(64) double lanes[kWidth];
    best.store_aligned(lanes);
    double m = lanes[0];
    for (std::size_t k = 1; k < kWidth; ++k) m = lanes[k] > m ? lanes[k] : m;
    return m;
  }

  static double sum(const double* x, std::size_t n) noexcept {
    Batch acc(0.0);
    std::size_t i = 0;
    for (; i + kWidth <= n; i += kWidth) acc += Batch::load_unaligned(x + i);
    if (i < n) acc += load_tail(x + i, n - i, 0.0);
    return xsimd::hadd(acc);
  }

  static double log_sum_exp(const double* x, std::size_t n) noexcept {
    const double m = max(x, n);
    if (m == kInf || m == -kInf) {
      // All −inf, or a +inf present; a NaN anywhere still wins.
      for (std::size_t i = 0; i < n; ++i)
        if (std::isnan(x[i])) return x[i];
      return m;
    }
    const Batch shift(m);
    Batch acc(0.0);
    std::size_t i = 0;
    for (; i + kWidth <= n; i += kWidth) acc += exp(Batch::load_unaligned(x + i) - shift);
    if (i < n) acc += exp(load_tail(x + i, n - i, -kInf) - shift);
    return m + std::log(xsimd::hadd(acc));  // NaN in x propagates through exp.
  }

  // Each segment's maximum m_j and Σ exp(x − m_j) as log_sum_exp() takes them; then m_j + log s_j for
  // kWidth segments at a time. A segment whose maximum is ±inf gives it (NaN where it holds a NaN).
  static void log_sum_exp_segments(const double* x, std::size_t segments, std::size_t width, double* out) noexcept {
    alignas(64) double tops[kWidth], sums[kWidth];
    for (std::size_t j0 = 0; j0 < segments; j0 += kWidth) {
      const std::size_t count = segments - j0 < kWidth ? segments - j0 : kWidth;
      for (std::size_t q = 0; q < kWidth; ++q) {
        tops[q] = 0.0, sums[q] = 1.0;  // unused lanes: log 1 = 0
        if (q >= count) continue;
        const double* segment = x + (j0 + q) * width;
        const double m = max(segment, width);
        if (m == kInf || m == -kInf) {
          tops[q] = m;
          for (std::size_t i = 0; i < width; ++i)
            if (std::isnan(segment[i])) tops[q] = segment[i];
          continue;
        }
        const Batch shift(m);
        Batch acc(0.0);
        std::size_t i = 0;
        for (; i + kWidth <= width; i += kWidth) acc += exp(Batch::load_unaligned(segment + i) - shift);
        if (i < width) acc += exp(load_tail(segment + i, width - i, -kInf) - shift);
        tops[q] = m;
        sums[q] = xsimd::hadd(acc);  // NaN in the segment propagates through exp
      }
      const Batch result = Batch::load_aligned(tops) + xsimd::log(Batch::load_aligned(sums));
      alignas(64) double lanes[kWidth];
      result.store_aligned(lanes);
      for (std::size_t q = 0; q < count; ++q) out[j0 + q] = lanes[q];
    }
  }

  static void exp_shifted(const double* x, std::size_t n, double shift, double* y) noexcept {
    const Batch s(shift);
    std::size_t i = 0;
    for (; i + kWidth <= n; i += kWidth) exp(Batch::load_unaligned(x + i) - s).store_unaligned(y + i);
    if (i < n) {
      alignas(64) double lanes[kWidth];
      exp(load_tail(x + i, n - i, -kInf) - s).store_aligned(lanes);
      for (std::size_t k = 0; i + k < n; ++k) y[i + k] = lanes[k];
    }
  }

  // The exponentials in full batches over the whole span (as exp_shifted), then each segment's sum as
  // sum() adds it: narrow segments (M < kWidth) do not take a tail batch of exponentials each.
  static void clamped_exp_sums(const double* x, std::size_t segments, std::size_t width, double shift, double* y,
                               double* sums) noexcept {
    const std::size_t n = segments * width;
    const Batch s(shift), one(1.0);
    std::size_t i = 0;
    for (; i + kWidth <= n; i += kWidth) xsimd::min(exp(Batch::load_unaligned(x + i) - s), one).store_unaligned(y + i);
    if (i < n) {
      alignas(64) double lanes[kWidth];
      xsimd::min(exp(load_tail(x + i, n - i, -kInf) - s), one).store_aligned(lanes);
      for (std::size_t k = 0; i + k < n; ++k) y[i + k] = lanes[k];
    }
    for (std::size_t j = 0; j < segments; ++j) sums[j] = sum(y + j * width, width);
  }

  // out_j = max_i delta_i + log_a[i n + j]; the index is carried as a double
  // (exact below 2^53) so that it selects with the same mask as the value.
  static void max_plus(const double* delta, const double* log_a, std::size_t n, double* out,
                       std::int32_t* argmax) noexcept {
    alignas(64) double lanes[kWidth];
    alignas(64) double index_lanes[kWidth];
    for (std::size_t j = 0; j < n; j += kWidth) {
      const std::size_t width = n - j < kWidth ? n - j : kWidth;
      Batch best(-kInf);
      Batch best_index(0.0);
      for (std::size_t i = 0; i < n; ++i) {
        const double* row = log_a + i * n + j;
        const Batch a = width == kWidth ? Batch::load_unaligned(row) : load_tail(row, width, -kInf);
        const Batch candidate = Batch(delta[i]) + a;
        const auto better = candidate > best;
        best = xsimd::select(better, candidate, best);
        best_index = xsimd::select(better, Batch(static_cast<double>(i)), best_index);
      }
      best.store_aligned(lanes);
      best_index.store_aligned(index_lanes);
      for (std::size_t k = 0; k < width; ++k) {
        out[j + k] = lanes[k];
        argmax[j + k] = static_cast<std::int32_t>(index_lanes[k]);
      }
    }
  }

  static KernelTable table() noexcept {
    return KernelTable{&log_sum_exp, &max, &sum, &exp_shifted, &max_plus, &clamped_exp_sums, &log_sum_exp_segments};
  }
};

}  // namespace avmap::kernels::detail
