// SIMD kernel bodies, written once over the xsimd architecture. Included
// only by the per-architecture translation units (simd_<target>.cpp), each
// compiled with that target's instruction-set flags.
#pragma once

#include "avmap/kernels/simd.hpp"

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <type_traits>
#include <utility>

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

  static double dot(const double* x, const double* y, std::size_t n) noexcept {
    Batch acc(0.0);
    std::size_t i = 0;
    for (; i + kWidth <= n; i += kWidth) acc = fused<double>(Batch::load_unaligned(x + i), Batch::load_unaligned(y + i), acc);
    if (i < n) acc = fused<double>(load_tail(x + i, n - i, 0.0), load_tail(y + i, n - i, 0.0), acc);
    return xsimd::hadd(acc);
  }

  // log_sum_exp's two parts. Where max m is ±inf (all −inf, or a +inf present) the result is m, or a NaN
  // of x (a NaN anywhere still wins); else it is m + log Σ exp(x − m), the sum from exp_sum.
  static double infinite_result(const double* x, std::size_t n, double m) noexcept {
    for (std::size_t i = 0; i < n; ++i)
      if (std::isnan(x[i])) return x[i];
    return m;
  }
  static double exp_sum(const double* x, std::size_t n, double m) noexcept {
    const Batch shift(m);
    Batch acc(0.0);
    std::size_t i = 0;
    for (; i + kWidth <= n; i += kWidth) acc += exp(Batch::load_unaligned(x + i) - shift);
    if (i < n) acc += exp(load_tail(x + i, n - i, -kInf) - shift);
    return xsimd::hadd(acc);  // NaN in x propagates through exp
  }

  static double log_sum_exp(const double* x, std::size_t n) noexcept {
    const double m = max(x, n);
    if (m == kInf || m == -kInf) return infinite_result(x, n, m);
    return m + std::log(exp_sum(x, n, m));
  }

  // log_sum_exp() of each segment, with the logarithms of kWidth segments taken at once.
  static void log_sum_exp_segments(const double* x, std::size_t segments, std::size_t width, double* out) noexcept {
    alignas(64) double tops[kWidth], sums[kWidth];
    for (std::size_t j0 = 0; j0 < segments; j0 += kWidth) {
      const std::size_t count = segments - j0 < kWidth ? segments - j0 : kWidth;
      for (std::size_t q = 0; q < kWidth; ++q) {
        tops[q] = 0.0, sums[q] = 1.0;  // unused lanes and infinite maxima: + log 1 = 0
        if (q >= count) continue;
        const double* segment = x + (j0 + q) * width;
        const double m = max(segment, width);
        if (m == kInf || m == -kInf) tops[q] = infinite_result(segment, width, m);
        else tops[q] = m, sums[q] = exp_sum(segment, width, m);
      }
      const Batch result = Batch::load_aligned(tops) + xsimd::log(Batch::load_aligned(sums));
      alignas(64) double lanes[kWidth];
      result.store_aligned(lanes);
      for (std::size_t q = 0; q < count; ++q) out[j0 + q] = lanes[q];
    }
  }

  // y_i = f(exp(x_i − shift)) in full batches, the tail through an aligned buffer (y may alias x).
  template <class F>
  static void map_exp_shifted(const double* x, std::size_t n, double shift, double* y, F f) noexcept {
    const Batch s(shift);
    std::size_t i = 0;
    for (; i + kWidth <= n; i += kWidth) f(exp(Batch::load_unaligned(x + i) - s)).store_unaligned(y + i);
    if (i < n) {
      alignas(64) double lanes[kWidth];
      f(exp(load_tail(x + i, n - i, -kInf) - s)).store_aligned(lanes);
      for (std::size_t k = 0; i + k < n; ++k) y[i + k] = lanes[k];
    }
  }

  static void exp_shifted(const double* x, std::size_t n, double shift, double* y) noexcept {
    map_exp_shifted(x, n, shift, y, [](const Batch& e) { return e; });
  }

  // The exponentials in full batches over the whole span, then each segment's sum as sum() adds it:
  // narrow segments (M < kWidth) do not take a tail batch of exponentials each.
  static void clamped_exp_sums(const double* x, std::size_t segments, std::size_t width, double shift, double* y,
                               double* sums) noexcept {
    map_exp_shifted(x, segments * width, shift, y, [](const Batch& e) { return xsimd::min(e, Batch(1.0)); });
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

  // max_plus for `rows` vectors delta (row stride ldd) at once: out row r (stride ldo) and argmax row r
  // (stride ldo) are max_plus of delta row r, each lane's comparisons the same as max_plus's (a strict >, i in
  // order), so the results are those of one row at a time. Each transition row's lanes are loaded once for a
  // tile of up to kMaxPlusRows rows.
  static constexpr std::size_t kMaxPlusRows = 4;
  static void max_plus_rows(const double* delta, std::size_t ldd, std::size_t rows, const double* log_a, std::size_t n,
                            double* out, std::int32_t* argmax, std::size_t ldo) noexcept {
    alignas(64) double lanes[kWidth];
    alignas(64) double index_lanes[kWidth];
    for (std::size_t r0 = 0; r0 < rows; r0 += kMaxPlusRows) {
      const std::size_t tile = rows - r0 < kMaxPlusRows ? rows - r0 : kMaxPlusRows;
      for (std::size_t j = 0; j < n; j += kWidth) {
        const std::size_t width = n - j < kWidth ? n - j : kWidth;
        Batch best[kMaxPlusRows], best_index[kMaxPlusRows];
        for (std::size_t r = 0; r < kMaxPlusRows; ++r) best[r] = Batch(-kInf), best_index[r] = Batch(0.0);
        for (std::size_t i = 0; i < n; ++i) {
          const double* row = log_a + i * n + j;
          const Batch a = width == kWidth ? Batch::load_unaligned(row) : load_tail(row, width, -kInf);
          const Batch index(static_cast<double>(i));
          for (std::size_t r = 0; r < tile; ++r) {
            const Batch candidate = Batch(delta[(r0 + r) * ldd + i]) + a;
            const auto better = candidate > best[r];
            best[r] = xsimd::select(better, candidate, best[r]);
            best_index[r] = xsimd::select(better, index, best_index[r]);
          }
        }
        for (std::size_t r = 0; r < tile; ++r) {
          best[r].store_aligned(lanes);
          best_index[r].store_aligned(index_lanes);
          for (std::size_t k = 0; k < width; ++k) {
            out[(r0 + r) * ldo + j + k] = lanes[k];
            argmax[(r0 + r) * ldo + j + k] = static_cast<std::int32_t>(index_lanes[k]);
          }
        }
      }
    }
  }

  // x·y + z rounded once. xsimd 8 has no AVX-512 fma (its generic one is x * y + z, which GCC contracts
  // into an FMA and clang does not), so that target takes the intrinsic.
  template <class T>
  static xsimd::batch<T, Arch> fused(const xsimd::batch<T, Arch>& x, const xsimd::batch<T, Arch>& y,
                                     const xsimd::batch<T, Arch>& z) noexcept {
#if defined(__AVX512F__)
    if constexpr (std::is_same_v<Arch, xsimd::avx512f> && std::is_same_v<T, double>)
      return xsimd::batch<T, Arch>(_mm512_fmadd_pd(x, y, z));
    if constexpr (std::is_same_v<Arch, xsimd::avx512f> && std::is_same_v<T, float>)
      return xsimd::batch<T, Arch>(_mm512_fmadd_ps(x, y, z));
#endif
    return xsimd::fma(x, y, z);
  }

  // multiply_packed over elements T (double, float): panels of kPanelBytes (8 doubles, 16 floats), so that a
  // panel row is the same registers in either type and the tile is the same shape.
  template <class T>
  struct Product {
    using B = xsimd::batch<T, Arch>;
    static constexpr std::size_t kLanes = B::size;
    static constexpr std::size_t kPanel = panel_width<T>;

    static B load_tail(const T* x, std::size_t n) noexcept {
      alignas(64) T buffer[kLanes];
      for (std::size_t i = 0; i < kLanes; ++i) buffer[i] = i < n ? x[i] : T(0);
      return B::load_aligned(buffer);
    }

    // The register tile: kTileRows rows of A by kTilePanels panels of B, as many accumulators as the target's
    // registers hold beside a panel row and a broadcast (AVX-512: 8 × 3 zmm of 32; AVX2: 6 × 2 ymm of 16; SSE2:
    // 2 × 4 xmm of 16).
    static constexpr std::size_t kPanelBatches = kPanel / kLanes;
    static constexpr std::size_t kTileRows = kPanelBatches == 1 ? 8 : kPanelBatches == 2 ? 6 : 2;
    static constexpr std::size_t kTilePanels = kPanelBatches == 1 ? 3 : 1;
    static constexpr std::size_t kWideTilePanels = 8 / kPanelBatches;  // a one-row tile: eight accumulators
    static_assert(kPanel % kLanes == 0);

    // One R × P-panel tile of C: acc = C (or 0), then acc += a_ip · B_p for p in order, one fused
    // multiply-add per product (SSE2 has none: a multiply and an add, unless the compiler contracts them).
    // `width` ≤ P · kPanel columns of C are valid. A's entry (r, p) at a[r·a_row + p·a_column]. With
    // `selected`, product p takes B's row selected[p] (multiply_packed_selected).
    template <std::size_t R, std::size_t P>
    static void tile(const T* a, std::size_t a_row, std::size_t a_column, std::size_t depth, const std::uint32_t* selected,
                     const T* packed, std::size_t panel_stride, T* c, std::size_t ldc, bool accumulate,
                     std::size_t width) noexcept {
      constexpr std::size_t V = P * kPanelBatches;
      B acc[R][V];
      for (std::size_t r = 0; r < R; ++r)
        for (std::size_t v = 0; v < V; ++v) {
          const std::size_t col = v * kLanes;
          const T* source = c + r * ldc + col;
          if (!accumulate) acc[r][v] = B(T(0));
          else if (col + kLanes <= width) acc[r][v] = B::load_unaligned(source);
          else acc[r][v] = load_tail(source, col < width ? width - col : 0);
        }
      const auto step = [&](std::size_t p, std::size_t row) {
        B b[V];
        for (std::size_t q = 0; q < P; ++q)
          for (std::size_t l = 0; l < kPanelBatches; ++l)
            b[q * kPanelBatches + l] = B::load_unaligned(packed + q * panel_stride + row * kPanel + l * kLanes);
        for (std::size_t r = 0; r < R; ++r) {
          const B x(a[r * a_row + p * a_column]);
          for (std::size_t v = 0; v < V; ++v) acc[r][v] = fused<T>(x, b[v], acc[r][v]);
        }
      };
      if (selected == nullptr)
        for (std::size_t p = 0; p < depth; ++p) step(p, p);
      else
        for (std::size_t p = 0; p < depth; ++p) step(p, selected[p]);
      for (std::size_t r = 0; r < R; ++r)
        for (std::size_t v = 0; v < V; ++v) {
          const std::size_t col = v * kLanes;
          T* target = c + r * ldc + col;
          if (col + kLanes <= width) {
            acc[r][v].store_unaligned(target);
          } else if (col < width) {
            alignas(64) T lanes[kLanes];
            acc[r][v].store_aligned(lanes);
            for (std::size_t k = 0; col + k < width; ++k) target[k] = lanes[k];
          }
        }
    }

    using TileFunction = void (*)(const T*, std::size_t, std::size_t, std::size_t, const std::uint32_t*, const T*, std::size_t,
                                  T*, std::size_t, bool, std::size_t) noexcept;
    // tile<r + 1, p + 1> at [r][p]: the full tile, and the narrower ones of the last rows and panels.
    template <std::size_t... Rs, std::size_t... Ps>
    static constexpr auto tile_table(std::index_sequence<Rs...>, std::index_sequence<Ps...> ps) noexcept {
      return std::array<std::array<TileFunction, sizeof...(Ps)>, sizeof...(Rs)>{tile_row<Rs + 1>(ps)...};
    }
    template <std::size_t R, std::size_t... Ps>
    static constexpr std::array<TileFunction, sizeof...(Ps)> tile_row(std::index_sequence<Ps...>) noexcept {
      return {&tile<R, Ps + 1>...};
    }

    // C = (or +=) A · B, B packed by pack_panels: rows of A a tile at a time (kept in L1 while every column tile
    // passes), B's panels streamed.
    static void multiply(const T* a, std::size_t a_row, std::size_t a_column, std::size_t rows, std::size_t depth,
                         const std::uint32_t* selected, const T* packed, std::size_t packed_depth, std::size_t cols, T* c,
                         std::size_t ldc, bool accumulate) noexcept {
      static constexpr auto tiles = tile_table(std::make_index_sequence<kTileRows>{}, std::make_index_sequence<kTilePanels>{});
      if (depth == 0) {  // no products (A and B may be empty, null): C = 0, or C unchanged
        if (!accumulate)
          for (std::size_t i = 0; i < rows; ++i) std::fill(c + i * ldc, c + i * ldc + cols, T(0));
        return;
      }
      const std::size_t panels = (cols + kPanel - 1) / kPanel;
      const std::size_t panel_stride = packed_depth * kPanel;
      if (rows == 1) {  // one row (a single sequence's recursion step): more panels per tile, for independent sums
        static constexpr auto wide = tile_row<1>(std::make_index_sequence<kWideTilePanels>{});
        for (std::size_t q0 = 0; q0 < panels; q0 += kWideTilePanels) {
          const std::size_t p = panels - q0 < kWideTilePanels ? panels - q0 : kWideTilePanels;
          const std::size_t col = q0 * kPanel;
          const std::size_t width = cols - col < p * kPanel ? cols - col : p * kPanel;
          wide[p - 1](a, a_row, a_column, depth, selected, packed + q0 * panel_stride, panel_stride, c + col, ldc, accumulate,
                      width);
        }
        return;
      }
      for (std::size_t i0 = 0; i0 < rows; i0 += kTileRows) {
        const std::size_t r = rows - i0 < kTileRows ? rows - i0 : kTileRows;
        for (std::size_t q0 = 0; q0 < panels; q0 += kTilePanels) {
          const std::size_t p = panels - q0 < kTilePanels ? panels - q0 : kTilePanels;
          const std::size_t col = q0 * kPanel;
          const std::size_t width = cols - col < p * kPanel ? cols - col : p * kPanel;
          tiles[r - 1][p - 1](a + i0 * a_row, a_row, a_column, depth, selected, packed + q0 * panel_stride, panel_stride,
                              c + i0 * ldc + col, ldc, accumulate, width);
        }
      }
    }
  };

  static void multiply_packed(const double* a, std::size_t lda, std::size_t rows, std::size_t depth, const double* packed,
                              std::size_t cols, double* c, std::size_t ldc, bool accumulate) noexcept {
    Product<double>::multiply(a, lda, 1, rows, depth, nullptr, packed, depth, cols, c, ldc, accumulate);
  }
  static void multiply_packed_single(const float* a, std::size_t lda, std::size_t rows, std::size_t depth, const float* packed,
                                     std::size_t cols, float* c, std::size_t ldc, bool accumulate) noexcept {
    Product<float>::multiply(a, lda, 1, rows, depth, nullptr, packed, depth, cols, c, ldc, accumulate);
  }
  static void multiply_packed_selected(const double* at, std::size_t ldat, std::size_t rows, const std::uint32_t* selected,
                                       std::size_t count, const double* packed, std::size_t packed_depth, std::size_t cols,
                                       double* c, std::size_t ldc, bool accumulate) noexcept {
    Product<double>::multiply(at, 1, ldat, rows, count, selected, packed, packed_depth, cols, c, ldc, accumulate);
  }

  // The natural form's quadratic features of `rows` frames (row stride ldx, d values each) for the upper
  // triangle's rows [first_row, last_row): out row t (stride ldo) = [1, x (with `leading`)], then x_i·x_j for
  // i in the range and j = i … d − 1, each product rounded once, as the scalar loop rounds it.
  template <class T>
  static void upper_products(const T* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                             std::size_t last_row, bool leading, T* out, std::size_t ldo) noexcept {
    using B = xsimd::batch<T, Arch>;
    constexpr std::size_t lanes = B::size;
    for (std::size_t t = 0; t < rows; ++t) {
      const T* row = x + t * ldx;
      T* p = out + t * ldo;
      if (leading) {
        *p++ = T(1);
        std::copy(row, row + d, p);
        p += d;
      }
      for (std::size_t i = first_row; i < last_row; ++i) {
        const B xi(row[i]);
        std::size_t j = i;
        for (; j + lanes <= d; j += lanes, p += lanes) (xi * B::load_unaligned(row + j)).store_unaligned(p);
        for (; j < d; ++j) *p++ = row[i] * row[j];
      }
    }
  }
  static void upper_products_double(const double* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                                    std::size_t last_row, bool leading, double* out, std::size_t ldo) noexcept {
    upper_products<double>(x, ldx, rows, d, first_row, last_row, leading, out, ldo);
  }
  static void upper_products_single(const float* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                                    std::size_t last_row, bool leading, float* out, std::size_t ldo) noexcept {
    upper_products<float>(x, ldx, rows, d, first_row, last_row, leading, out, ldo);
  }

  static KernelTable table() noexcept {
    return KernelTable{&log_sum_exp,          &max, &sum, &dot, &exp_shifted, &max_plus, &clamped_exp_sums, &log_sum_exp_segments,
                       &multiply_packed,      &multiply_packed_selected, &multiply_packed_single, &upper_products_double,
                       &upper_products_single, &max_plus_rows};
  }
};

}  // namespace avmap::kernels::detail
