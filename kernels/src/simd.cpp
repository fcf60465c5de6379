#include "avmap/kernels/simd.hpp"

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace avmap::kernels {
namespace detail {
KernelTable make_table_sse2() noexcept;
KernelTable make_table_avx2() noexcept;
KernelTable make_table_avx512() noexcept;
}  // namespace detail

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Tables {
  KernelTable sse2 = detail::make_table_sse2();
  KernelTable avx2 = detail::make_table_avx2();
  KernelTable avx512 = detail::make_table_avx512();
  SimdTarget best = choose_best();

  SimdTarget choose_best() const noexcept {
    const auto cpu = xsimd::available_architectures();
    if (cpu.avx512f && avx512.max != nullptr) return SimdTarget::avx512;
    if (cpu.avx2 && cpu.fma3_avx2 && avx2.max != nullptr) return SimdTarget::avx2;
    return SimdTarget::sse2;
  }
};

const Tables& tables() noexcept {
  static const Tables instance;
  return instance;
}

const KernelTable& active() noexcept {
  static const KernelTable& table = kernel_table(tables().best);
  return table;
}

}  // namespace

SimdTarget active_target() noexcept { return tables().best; }

bool target_available(SimdTarget target) noexcept {
  const auto cpu = xsimd::available_architectures();
  switch (target) {
    case SimdTarget::sse2: return tables().sse2.max != nullptr;
    case SimdTarget::avx2: return cpu.avx2 && cpu.fma3_avx2 && tables().avx2.max != nullptr;
    case SimdTarget::avx512: return cpu.avx512f && tables().avx512.max != nullptr;
  }
  return false;
}

std::string_view target_name(SimdTarget target) noexcept {
  switch (target) {
    case SimdTarget::sse2: return "sse2";
    case SimdTarget::avx2: return "avx2+fma";
    case SimdTarget::avx512: return "avx512";
  }
  return "unknown";
}

const KernelTable& kernel_table(SimdTarget target) noexcept {
  switch (target) {
    case SimdTarget::avx512: return tables().avx512;
    case SimdTarget::avx2: return tables().avx2;
    case SimdTarget::sse2: break;
  }
  return tables().sse2;
}

double log_sum_exp(std::span<const double> x) noexcept { return active().log_sum_exp(x.data(), x.size()); }
double max(std::span<const double> x) noexcept { return active().max(x.data(), x.size()); }
double sum(std::span<const double> x) noexcept { return active().sum(x.data(), x.size()); }

double dot(std::span<const double> x, std::span<const double> y) noexcept { return active().dot(x.data(), y.data(), x.size()); }
void exp_shifted(std::span<const double> x, double shift, std::span<double> y) noexcept {
  active().exp_shifted(x.data(), x.size(), shift, y.data());
}
void max_plus(std::span<const double> delta, const double* log_a, std::span<double> out,
              std::span<std::int32_t> argmax) noexcept {
  active().max_plus(delta.data(), log_a, delta.size(), out.data(), argmax.data());
}
void max_plus_rows(const double* delta, std::size_t ldd, std::size_t rows, const double* log_a, std::size_t n, double* out,
                   std::int32_t* argmax, std::size_t ldo) noexcept {
  active().max_plus_rows(delta, ldd, rows, log_a, n, out, argmax, ldo);
}

void clamped_exp_sums(std::span<const double> x, double shift, std::size_t width, std::span<double> y,
                      std::span<double> sums) noexcept {
  active().clamped_exp_sums(x.data(), sums.size(), width, shift, y.data(), sums.data());
}

void log_sum_exp_segments(std::span<const double> x, std::size_t width, std::span<double> out) noexcept {
  active().log_sum_exp_segments(x.data(), out.size(), width, out.data());
}

std::size_t packed_size(std::size_t depth, std::size_t cols) noexcept { return packed_size<double>(depth, cols); }

namespace {
template <class T>
void pack(const T* b, std::size_t ldb, std::size_t depth, std::size_t cols, T* packed) noexcept {
  constexpr std::size_t w = panel_width<T>;
  for (std::size_t q = 0; q * w < cols; ++q)
    for (std::size_t p = 0; p < depth; ++p)
      for (std::size_t l = 0; l < w; ++l) {
        const std::size_t j = q * w + l;
        *packed++ = j < cols ? b[p * ldb + j] : T(0);
      }
}
}  // namespace

void pack_panels(const double* b, std::size_t ldb, std::size_t depth, std::size_t cols, double* packed) noexcept {
  pack(b, ldb, depth, cols, packed);
}
void pack_panels(const float* b, std::size_t ldb, std::size_t depth, std::size_t cols, float* packed) noexcept {
  pack(b, ldb, depth, cols, packed);
}

void multiply_packed(const double* a, std::size_t lda, std::size_t rows, std::size_t depth, const double* packed,
                     std::size_t cols, double* c, std::size_t ldc, bool accumulate) noexcept {
  active().multiply_packed(a, lda, rows, depth, packed, cols, c, ldc, accumulate);
}
void multiply_packed(const float* a, std::size_t lda, std::size_t rows, std::size_t depth, const float* packed,
                     std::size_t cols, float* c, std::size_t ldc, bool accumulate) noexcept {
  active().multiply_packed_single(a, lda, rows, depth, packed, cols, c, ldc, accumulate);
}

void multiply_packed_selected(const double* at, std::size_t ldat, std::size_t rows, std::span<const std::uint32_t> selected,
                              const double* packed, std::size_t packed_depth, std::size_t cols, double* c, std::size_t ldc,
                              bool accumulate) noexcept {
  active().multiply_packed_selected(at, ldat, rows, selected.data(), selected.size(), packed, packed_depth, cols, c, ldc,
                                    accumulate);
}

void upper_products(const double* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                    std::size_t last_row, bool leading, double* out, std::size_t ldo) noexcept {
  active().upper_products(x, ldx, rows, d, first_row, last_row, leading, out, ldo);
}
void upper_products(const float* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                    std::size_t last_row, bool leading, float* out, std::size_t ldo) noexcept {
  active().upper_products_single(x, ldx, rows, d, first_row, last_row, leading, out, ldo);
}

namespace reference {

double max(std::span<const double> x) noexcept {
  double m = -kInf;
  for (double v : x) m = v > m ? v : m;
  return m;
}

double sum(std::span<const double> x) noexcept {
  double s = 0.0;
  for (double v : x) s += v;
  return s;
}

double dot(std::span<const double> x, std::span<const double> y) noexcept {
  double s = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) s += x[i] * y[i];
  return s;
}

double log_sum_exp(std::span<const double> x) noexcept {
  for (double v : x)
    if (std::isnan(v)) return v;
  const double m = max(x);
  if (m == kInf || m == -kInf) return m;
  double s = 0.0;
  for (double v : x) s += std::exp(v - m);
  return m + std::log(s);
}

void exp_shifted(std::span<const double> x, double shift, std::span<double> y) noexcept {
  for (std::size_t i = 0; i < x.size(); ++i) y[i] = std::exp(x[i] - shift);
}

void max_plus(std::span<const double> delta, const double* log_a, std::span<double> out,
              std::span<std::int32_t> argmax) noexcept {
  const std::size_t n = delta.size();
  for (std::size_t j = 0; j < n; ++j) {
    double best = -kInf;
    std::int32_t index = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double candidate = delta[i] + log_a[i * n + j];
      if (candidate > best) {
        best = candidate;
        index = static_cast<std::int32_t>(i);
      }
    }
    out[j] = best;
    argmax[j] = index;
  }
}

void clamped_exp_sums(std::span<const double> x, double shift, std::size_t width, std::span<double> y,
                      std::span<double> sums) noexcept {
  for (std::size_t j = 0; j < sums.size(); ++j) {
    double s = 0.0;
    for (std::size_t i = j * width; i < (j + 1) * width; ++i) {
      y[i] = std::min(std::exp(x[i] - shift), 1.0);
      s += y[i];
    }
    sums[j] = s;
  }
}

void log_sum_exp_segments(std::span<const double> x, std::size_t width, std::span<double> out) noexcept {
  for (std::size_t j = 0; j < out.size(); ++j) out[j] = log_sum_exp(x.subspan(j * width, width));
}

namespace {
// c_ij (+)= Σ_p a_ip b_{row(p), j} by std::fma in the order of p, a_ip at a[i·a_row + p·a_column].
template <class T, class Row>
void packed_product(const T* a, std::size_t a_row, std::size_t a_column, std::size_t rows, std::size_t depth, Row row,
                    const T* packed, std::size_t packed_depth, std::size_t cols, T* c, std::size_t ldc,
                    bool accumulate) noexcept {
  constexpr std::size_t w = panel_width<T>;
  for (std::size_t i = 0; i < rows; ++i)
    for (std::size_t j = 0; j < cols; ++j) {
      // Indices, not pointers: with depth 0 the operands may be empty (null).
      const std::size_t b = j / w * packed_depth * w + j % w;
      T sum = accumulate ? c[i * ldc + j] : T(0);
      for (std::size_t p = 0; p < depth; ++p) sum = std::fma(a[i * a_row + p * a_column], packed[b + row(p) * w], sum);
      c[i * ldc + j] = sum;
    }
}
}  // namespace

void multiply_packed(const double* a, std::size_t lda, std::size_t rows, std::size_t depth, const double* packed,
                     std::size_t cols, double* c, std::size_t ldc, bool accumulate) noexcept {
  packed_product(a, lda, 1, rows, depth, [](std::size_t p) { return p; }, packed, depth, cols, c, ldc, accumulate);
}

void multiply_packed(const float* a, std::size_t lda, std::size_t rows, std::size_t depth, const float* packed,
                     std::size_t cols, float* c, std::size_t ldc, bool accumulate) noexcept {
  packed_product(a, lda, 1, rows, depth, [](std::size_t p) { return p; }, packed, depth, cols, c, ldc, accumulate);
}

void multiply_packed_selected(const double* at, std::size_t ldat, std::size_t rows, std::span<const std::uint32_t> selected,
                              const double* packed, std::size_t packed_depth, std::size_t cols, double* c, std::size_t ldc,
                              bool accumulate) noexcept {
  packed_product(at, 1, ldat, rows, selected.size(), [&](std::size_t p) { return std::size_t(selected[p]); }, packed,
                 packed_depth, cols, c, ldc, accumulate);
}

}  // namespace reference
}  // namespace avmap::kernels
