// Vectorized span kernels: log-sum-exp, shifted exp, max, sum, the forward
// pass's clamped exp with segment sums, the max-plus step of the Viterbi recursion, and a matrix product
// with a packed right-hand side. Each has a scalar twin in
// avmap::kernels::reference, which the tests hold the SIMD paths to.
//
// The SIMD bodies are written once as templates over the xsimd
// architecture (kernels/src/simd_impl.hpp) and instantiated for SSE2,
// AVX2+FMA and AVX-512; the best one the CPU supports is chosen at start-up.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace avmap::kernels {

// log Σ_i exp(x_i), computed as m + log Σ_i exp(x_i − m) with m = max_i x_i.
// Empty or all −inf: −inf. Any +inf: +inf. Any NaN: NaN.
double log_sum_exp(std::span<const double> x) noexcept;

// out_j = log_sum_exp of x's segment j, x[j·width, (j + 1)·width), for j < out.size() (x.size() ==
// width · out.size(), width ≥ 1): a state's mixture components at once, for every state, with the
// logarithms taken together.
void log_sum_exp_segments(std::span<const double> x, std::size_t width, std::span<double> out) noexcept;

// max_i x_i; −inf for an empty span. NaN inputs give an unspecified element.
double max(std::span<const double> x) noexcept;

// Σ_i x_i.
double sum(std::span<const double> x) noexcept;

// Σ_i x_i y_i (y.size() == x.size()), in the same partial sums as sum() (the order depends on the
// target and the length, not on where the spans lie).
double dot(std::span<const double> x, std::span<const double> y) noexcept;

// y_i = exp(x_i − shift). y may alias x; y.size() == x.size().
void exp_shifted(std::span<const double> x, double shift, std::span<double> y) noexcept;

// y_i = min(exp(x_i − shift), 1) and sums_j = Σ_{i < width} y_{j·width + i}, j < sums.size(), with
// x.size() == y.size() == width · sums.size(): the forward pass's emissions (a state's mixture components
// are `width` consecutive log-joints). y may alias x. Each sum adds its segment as sum() does.
void clamped_exp_sums(std::span<const double> x, double shift, std::size_t width, std::span<double> y,
                      std::span<double> sums) noexcept;

// One step of the Viterbi recursion (Rabiner 1989 eq. 33a):
//   out_j = max_i (delta_i + log_a[i·n + j]),  argmax_j = the smallest such i,
// with log_a the n×n row-major log transition matrix (row = from-state).
void max_plus(std::span<const double> delta, const double* log_a, std::span<double> out,
              std::span<std::int32_t> argmax) noexcept;
// The same step for `rows` sequences in lock-step: delta's row r (row stride ldd, n values) into out's and
// argmax's row r (row stride ldo), each exactly what max_plus gives that row alone.
void max_plus_rows(const double* delta, std::size_t ldd, std::size_t rows, const double* log_a, std::size_t n, double* out,
                   std::int32_t* argmax, std::size_t ldo) noexcept;

// A matrix product with a right-hand side packed once and reused (the natural-form densities' weights):
//   C = A · B  (accumulate: C += A · B),  C rows × cols with row stride ldc, A rows × depth with row stride lda,
// both row-major, B depth × cols packed by pack_panels. Each c_ij adds its products a_ip b_pj to c_ij (or 0) in
// the order p = 0, 1, …, depth − 1, by fused multiply-adds (SSE2, which has none: a multiply and an add, unless
// the compiler contracts them), so the result does not
// depend on the target beyond that, nor on the blocking. A and B are read as they lie: the caller keeps depth
// to what fits in cache (a few hundred). In double or in single precision (float A, B and C: twice the
// elements per register, so about twice the rate; the same order of sums, in float).
// Panels are 64 bytes wide: 8 doubles or 16 floats.
template <class T>
inline constexpr std::size_t panel_width = 64 / sizeof(T);
inline constexpr std::size_t kPanelWidth = panel_width<double>;
// Elements that pack_panels writes for a depth × cols matrix: ⌈cols/w⌉ panels of depth × w, w = panel_width<T>.
template <class T>
constexpr std::size_t packed_size(std::size_t depth, std::size_t cols) noexcept {
  return (cols + panel_width<T> - 1) / panel_width<T> * depth * panel_width<T>;
}
std::size_t packed_size(std::size_t depth, std::size_t cols) noexcept;  // packed_size<double>
// B (depth × cols, row-major, row stride ldb) into panels of w columns, each depth × w row-major, the last
// padded with zeros.
void pack_panels(const double* b, std::size_t ldb, std::size_t depth, std::size_t cols, double* packed) noexcept;
void pack_panels(const float* b, std::size_t ldb, std::size_t depth, std::size_t cols, float* packed) noexcept;
void multiply_packed(const double* a, std::size_t lda, std::size_t rows, std::size_t depth, const double* packed,
                     std::size_t cols, double* c, std::size_t ldc, bool accumulate) noexcept;
void multiply_packed(const float* a, std::size_t lda, std::size_t rows, std::size_t depth, const float* packed,
                     std::size_t cols, float* c, std::size_t ldc, bool accumulate) noexcept;
// The same over some rows of B, with A given transposed: C (+)= Atᵀ · B[selected, :], At selected.size() × rows
// (row-major, row stride ldat: its row p multiplies B's row selected[p]), B packed_depth × cols packed by
// pack_panels, selected[p] < packed_depth: a product whose A has zero columns skips them (the sums take their
// products in the order of `selected`). At is what a pass along the frames writes, a frame's row at a time.
void multiply_packed_selected(const double* at, std::size_t ldat, std::size_t rows, std::span<const std::uint32_t> selected,
                              const double* packed, std::size_t packed_depth, std::size_t cols, double* c, std::size_t ldc,
                              bool accumulate) noexcept;

// The natural-form densities' features of `rows` frames x (row stride ldx, d values each) for the rows
// [first_row, last_row) of the upper triangle: out's row t (stride ldo) is [1, x_t] when `leading`, then
// x_ti · x_tj for i in the range and j = i, …, d − 1 in that order (each product rounded once: the same bits
// on every target).
void upper_products(const double* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                    std::size_t last_row, bool leading, double* out, std::size_t ldo) noexcept;
void upper_products(const float* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                    std::size_t last_row, bool leading, float* out, std::size_t ldo) noexcept;

// The instruction sets the kernels are compiled for.
enum class SimdTarget { sse2, avx2, avx512 };

// The target the dispatched kernels above use on this CPU.
SimdTarget active_target() noexcept;
bool target_available(SimdTarget target) noexcept;
std::string_view target_name(SimdTarget target) noexcept;

// The same kernels for one named target (which must be available), so that
// tests can reach every instantiation, not only the dispatched one.
struct KernelTable {
  double (*log_sum_exp)(const double* x, std::size_t n) noexcept;
  double (*max)(const double* x, std::size_t n) noexcept;
  double (*sum)(const double* x, std::size_t n) noexcept;
  double (*dot)(const double* x, const double* y, std::size_t n) noexcept;
  void (*exp_shifted)(const double* x, std::size_t n, double shift, double* y) noexcept;
  void (*max_plus)(const double* delta, const double* log_a, std::size_t n, double* out,
                   std::int32_t* argmax) noexcept;
  void (*clamped_exp_sums)(const double* x, std::size_t segments, std::size_t width, double shift, double* y,
                           double* sums) noexcept;
  void (*log_sum_exp_segments)(const double* x, std::size_t segments, std::size_t width, double* out) noexcept;
  void (*multiply_packed)(const double* a, std::size_t lda, std::size_t rows, std::size_t depth, const double* packed,
                          std::size_t cols, double* c, std::size_t ldc, bool accumulate) noexcept;
  void (*multiply_packed_selected)(const double* at, std::size_t ldat, std::size_t rows, const std::uint32_t* selected,
                                   std::size_t count, const double* packed, std::size_t packed_depth, std::size_t cols,
                                   double* c, std::size_t ldc, bool accumulate) noexcept;
  void (*multiply_packed_single)(const float* a, std::size_t lda, std::size_t rows, std::size_t depth, const float* packed,
                                 std::size_t cols, float* c, std::size_t ldc, bool accumulate) noexcept;
  void (*upper_products)(const double* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                         std::size_t last_row, bool leading, double* out, std::size_t ldo) noexcept;
  void (*upper_products_single)(const float* x, std::size_t ldx, std::size_t rows, std::size_t d, std::size_t first_row,
                                std::size_t last_row, bool leading, float* out, std::size_t ldo) noexcept;
  void (*max_plus_rows)(const double* delta, std::size_t ldd, std::size_t rows, const double* log_a, std::size_t n, double* out,
                        std::int32_t* argmax, std::size_t ldo) noexcept;
};
const KernelTable& kernel_table(SimdTarget target) noexcept;

namespace reference {
double log_sum_exp(std::span<const double> x) noexcept;
double max(std::span<const double> x) noexcept;
double sum(std::span<const double> x) noexcept;
double dot(std::span<const double> x, std::span<const double> y) noexcept;
void exp_shifted(std::span<const double> x, double shift, std::span<double> y) noexcept;
void max_plus(std::span<const double> delta, const double* log_a, std::span<double> out,
              std::span<std::int32_t> argmax) noexcept;
void clamped_exp_sums(std::span<const double> x, double shift, std::size_t width, std::span<double> y,
                      std::span<double> sums) noexcept;
void log_sum_exp_segments(std::span<const double> x, std::size_t width, std::span<double> out) noexcept;
// The same sums as multiply_packed's, each by std::fma in order (the SSE2 target rounds its products apart).
void multiply_packed(const double* a, std::size_t lda, std::size_t rows, std::size_t depth, const double* packed,
                     std::size_t cols, double* c, std::size_t ldc, bool accumulate) noexcept;
// By std::fma in float (one rounding per product, as the FMA targets).
void multiply_packed(const float* a, std::size_t lda, std::size_t rows, std::size_t depth, const float* packed,
                     std::size_t cols, float* c, std::size_t ldc, bool accumulate) noexcept;
void multiply_packed_selected(const double* at, std::size_t ldat, std::size_t rows, std::span<const std::uint32_t> selected,
                              const double* packed, std::size_t packed_depth, std::size_t cols, double* c, std::size_t ldc,
                              bool accumulate) noexcept;
}  // namespace reference

}  // namespace avmap::kernels
