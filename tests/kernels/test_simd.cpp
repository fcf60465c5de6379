// The SIMD span kernels against their scalar reference twins, for every
// compiled target the CPU supports, over sizes that exercise loop tails.
#include "avmap/kernels/simd.hpp"

#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <utility>
#include <type_traits>
#include <vector>

using namespace avmap::kernels;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
const std::vector<std::size_t> kSizes = {0, 1, 2, 3, 4, 5, 7, 8, 9, 15, 16, 17, 31, 32, 33, 63, 64, 65, 154, 255, 1000};

std::vector<double> random_values(std::size_t n, std::mt19937_64& rng, bool with_neg_inf) {
  std::uniform_real_distribution<double> u(-60.0, 8.0);
  std::vector<double> x(n);
  for (auto& v : x) v = u(rng);
  if (with_neg_inf)
    for (std::size_t i = 0; i < n; i += 5) x[i] = -kInf;
  return x;
}

// Each kernel test runs once per compiled target, as its own test case; a
// target this CPU lacks reports Skipped (never a silent pass).
#define AVMAP_FOR_EACH_TARGET(title, body)                                                         \
  TEST_CASE(title " [SSE2]", "[kernels][simd][sse2]") { body(SimdTarget::sse2); }                \
  TEST_CASE(title " [AVX2+FMA]", "[kernels][simd][avx2]") {                                      \
    if (!target_available(SimdTarget::avx2)) AVMAP_SKIP("this CPU has no AVX2+FMA");             \
    body(SimdTarget::avx2);                                                                      \
  }                                                                                              \
  TEST_CASE(title " [AVX-512]", "[kernels][simd][avx512]") {                                     \
    if (!target_available(SimdTarget::avx512)) AVMAP_SKIP("this CPU has no AVX-512 (F, CD, DQ, BW)"); \
    body(SimdTarget::avx512);                                                                    \
  }
}  // namespace

TEST_CASE("the dispatched target is available and compiled", "[kernels][simd]") {
  REQUIRE(target_available(active_target()));
  REQUIRE(kernel_table(active_target()).log_sum_exp != nullptr);
  REQUIRE(target_available(SimdTarget::sse2));
}

namespace {
void check_span_kernels(SimdTarget target) {
  std::mt19937_64 rng(42);
  {
    const KernelTable& k = kernel_table(target);
    for (std::size_t n : kSizes) {
      for (bool neg_inf : {false, true}) {
        INFO("target " << target_name(target) << ", n = " << n << ", -inf entries " << neg_inf);
        const auto x = random_values(n, rng, neg_inf);
        const double lse_ref = reference::log_sum_exp(x);
        const double lse = k.log_sum_exp(x.data(), n);
        if (std::isinf(lse_ref)) {
          CHECK(lse == lse_ref);
        } else {
          CHECK(std::abs(lse - lse_ref) <= 1e-14 * (1.0 + std::abs(lse_ref)));
        }
        CHECK(k.max(x.data(), n) == reference::max(x));
        if (!neg_inf) {
          double scale = 0.0;
          for (double v : x) scale += std::abs(v);
          CHECK(std::abs(k.sum(x.data(), n) - reference::sum(x)) <= 1e-13 * (1.0 + scale));
          // dot: against the reference, and where the spans lie does not change a bit.
          const auto w = random_values(n, rng, false);
          double product_scale = 0.0;
          for (std::size_t i = 0; i < n; ++i) product_scale += std::abs(x[i] * w[i]);
          const double d = k.dot(x.data(), w.data(), n);
          CHECK(std::abs(d - reference::dot(x, w)) <= 1e-13 * (1.0 + product_scale));
          std::vector<double> shifted_x(n + 3), shifted_w(n + 1);
          std::copy(x.begin(), x.end(), shifted_x.begin() + 3);
          std::copy(w.begin(), w.end(), shifted_w.begin() + 1);
          CHECK(k.dot(shifted_x.data() + 3, shifted_w.data() + 1, n) == d);
        }
        std::vector<double> y(n), y_ref(n);
        const double top = reference::max(x);
        const double shift = std::isfinite(top) ? top : 0.0;
        k.exp_shifted(x.data(), n, shift, y.data());
        reference::exp_shifted(x, shift, y_ref);
        for (std::size_t i = 0; i < n; ++i) CHECK(std::abs(y[i] - y_ref[i]) <= 2e-16 * 4 * std::abs(y_ref[i]));
        // In place (y aliasing x) gives the same.
        auto z = x;
        k.exp_shifted(z.data(), n, shift, z.data());
        CHECK(z == y);
      }
    }
  }
}

void check_log_sum_exp_edges(SimdTarget target) {
  {
    const KernelTable& k = kernel_table(target);
    INFO("target " << target_name(target));
    std::vector<double> empty;
    CHECK(k.log_sum_exp(empty.data(), 0) == -kInf);
    std::vector<double> all_neg_inf(11, -kInf);
    CHECK(k.log_sum_exp(all_neg_inf.data(), 11) == -kInf);
    std::vector<double> with_inf = {1.0, kInf, 3.0};
    CHECK(k.log_sum_exp(with_inf.data(), 3) == kInf);
    std::vector<double> with_nan = {1.0, 2.0, std::nan(""), 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0};
    CHECK(std::isnan(k.log_sum_exp(with_nan.data(), with_nan.size())));
    std::vector<double> nan_and_inf = {kInf, std::nan("")};
    CHECK(std::isnan(k.log_sum_exp(nan_and_inf.data(), 2)));
    // Large magnitudes do not overflow: log(e^1000 + e^1000) = 1000 + log 2.
    std::vector<double> big = {1000.0, 1000.0};
    CHECK(k.log_sum_exp(big.data(), 2) == Approx(1000.0 + std::log(2.0)).epsilon(1e-15));
  }
}

void check_max_plus(SimdTarget target) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-20.0, 0.0);
  {
    const KernelTable& k = kernel_table(target);
    for (std::size_t n : kSizes) {
      if (n == 0) continue;
      INFO("target " << target_name(target) << ", n = " << n);
      std::vector<double> delta(n), log_a(n * n);
      for (auto& v : delta) v = u(rng);
      for (std::size_t i = 0; i < n * n; ++i) log_a[i] = (i % 7 == 3) ? -kInf : u(rng);
      delta[0] = -kInf;
      std::vector<double> out(n), out_ref(n);
      std::vector<std::int32_t> arg(n), arg_ref(n);
      k.max_plus(delta.data(), log_a.data(), n, out.data(), arg.data());
      reference::max_plus(delta, log_a.data(), out_ref, arg_ref);
      CHECK(out == out_ref);
      CHECK(arg == arg_ref);
    }
    // Ties go to the lowest index; an all −inf column gives index 0.
    std::vector<double> delta(9, 0.0), log_a(81, -1.0), out(9);
    std::vector<std::int32_t> arg(9, -1);
    for (std::size_t i = 0; i < 9; ++i) log_a[i * 9 + 4] = -kInf;
    k.max_plus(delta.data(), log_a.data(), 9, out.data(), arg.data());
    for (std::size_t j = 0; j < 9; ++j) {
      CHECK(arg[j] == 0);
      CHECK(out[j] == (j == 4 ? -kInf : -1.0));
    }
  }
  // Several rows at once (tiles of 4 and their remainders, strided): each row exactly max_plus's, ties included.
  const KernelTable& k = kernel_table(target);
  for (std::size_t n : {1, 3, 8, 9, 24, 48}) {
    std::vector<double> log_a(n * n);
    for (std::size_t i = 0; i < n * n; ++i) log_a[i] = (i % 7 == 3) ? -kInf : std::round(u(rng));  // rounded: ties
    for (std::size_t rows : {1, 3, 4, 5, 8, 9}) {
      INFO("target " << target_name(target) << ", n = " << n << ", " << rows << " rows");
      const std::size_t ldd = n + 1, ldo = n + 3;
      std::vector<double> delta(rows * ldd);
      for (auto& v : delta) v = std::round(u(rng));
      std::vector<double> out(rows * ldo, 5.0), out_ref(rows * ldo, 5.0);
      std::vector<std::int32_t> arg(rows * ldo, -7), arg_ref(rows * ldo, -7);
      k.max_plus_rows(delta.data(), ldd, rows, log_a.data(), n, out.data(), arg.data(), ldo);
      for (std::size_t r = 0; r < rows; ++r)
        k.max_plus(delta.data() + r * ldd, log_a.data(), n, out_ref.data() + r * ldo, arg_ref.data() + r * ldo);
      CHECK(out == out_ref);
      CHECK(arg == arg_ref);
    }
  }
}

void check_clamped_exp_sums(SimdTarget target) {
  std::mt19937_64 rng(11);
  const KernelTable& k = kernel_table(target);
  for (std::size_t width : {1, 2, 3, 7, 8, 9, 16, 17, 33})
    for (std::size_t segments : {0, 1, 5, 48}) {
      for (bool neg_inf : {false, true}) {
        INFO("target " << target_name(target) << ", " << segments << " segments of " << width << ", -inf entries " << neg_inf);
        const std::size_t n = width * segments;
        const auto x = random_values(n, rng, neg_inf);
        const double top = reference::max(x);
        const double shift = std::isfinite(top) ? top - 2.0 : 0.0;  // some entries above the shift: clamped at one
        std::vector<double> y(n), sums(segments), y_ref(n), sums_ref(segments);
        k.clamped_exp_sums(x.data(), segments, width, shift, y.data(), sums.data());
        reference::clamped_exp_sums(x, shift, width, y_ref, sums_ref);
        for (std::size_t i = 0; i < n; ++i) {
          CHECK(y[i] <= 1.0);
          CHECK(std::abs(y[i] - y_ref[i]) <= 2e-16 * 4 * std::abs(y_ref[i]));
        }
        for (std::size_t j = 0; j < segments; ++j) {
          CHECK(std::abs(sums[j] - sums_ref[j]) <= 1e-14 * (1.0 + sums_ref[j]));
          CHECK(sums[j] == k.sum(y.data() + j * width, width));  // each segment added as sum() adds it
        }
        auto z = x;  // in place
        std::vector<double> z_sums(segments);
        k.clamped_exp_sums(z.data(), segments, width, shift, z.data(), z_sums.data());
        CHECK(z == y);
        CHECK(z_sums == sums);
      }
    }
}

void check_log_sum_exp_segments(SimdTarget target) {
  std::mt19937_64 rng(13);
  const KernelTable& k = kernel_table(target);
  for (std::size_t width : {1, 2, 3, 7, 8, 9, 17})
    for (std::size_t segments : {0, 1, 5, 8, 9, 48}) {
      for (bool neg_inf : {false, true}) {
        INFO("target " << target_name(target) << ", " << segments << " segments of " << width << ", -inf entries " << neg_inf);
        auto x = random_values(width * segments, rng, neg_inf);
        if (segments >= 5) {  // a segment all −inf, one with +inf, one with a NaN
          std::fill(x.begin() + 1 * width, x.begin() + 2 * width, -kInf);
          x[2 * width + width / 2] = kInf;
          x[3 * width] = std::nan("");
        }
        std::vector<double> out(segments), expected(segments);
        k.log_sum_exp_segments(x.data(), segments, width, out.data());
        reference::log_sum_exp_segments(x, width, expected);
        for (std::size_t j = 0; j < segments; ++j) {
          if (std::isnan(expected[j])) CHECK(std::isnan(out[j]));
          else if (std::isinf(expected[j])) CHECK(out[j] == expected[j]);
          else CHECK(std::abs(out[j] - expected[j]) <= 1e-14 * (1.0 + std::abs(expected[j])));
        }
      }
    }
}

// multiply_packed against its scalar twin over every tile remainder (rows, panels, columns of the last panel),
// with strided A and C whose padding columns must stay untouched. With fused multiply-adds (AVX2, AVX-512) each
// element is the twin's sum to the bit; SSE2 rounds its products apart, so it is held to a bound.
void check_multiply_packed(SimdTarget target) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const KernelTable& k = kernel_table(target);
  const bool fused = target != SimdTarget::sse2;
  for (std::size_t rows : {0, 1, 2, 5, 8, 9, 13, 17})
    for (std::size_t depth : {0, 1, 3, 64})
      for (std::size_t cols : {1, 3, 8, 9, 16, 24, 25, 31, 48, 57})
        for (bool accumulate : {false, true}) {
          INFO("target " << target_name(target) << ", " << rows << " × " << depth << " by " << depth << " × " << cols
                         << (accumulate ? ", accumulating" : ""));
          const std::size_t lda = depth + 3, ldb = cols + 2, ldc = cols + 5;
          std::vector<double> a(rows * lda), b(depth * ldb), c(rows * ldc);
          for (auto& v : a) v = u(rng);
          for (auto& v : b) v = u(rng);
          for (auto& v : c) v = u(rng);
          std::vector<double> packed(packed_size(depth, cols), std::nan(""));
          pack_panels(b.data(), ldb, depth, cols, packed.data());
          // Wrong elements of `out` against the twin's `expected` (and the twin against its own sum recomputed from
          // the unpacked operands, factors(i, j, p) = (a, b) of product p), and padding columns of C touched.
          const auto mismatches = [&](const std::vector<double>& out, const std::vector<double>& expected,
                                      std::size_t terms, auto factors) {
            std::size_t wrong = 0, padding_touched = 0;
            for (std::size_t i = 0; i < rows; ++i)
              for (std::size_t j = 0; j < ldc; ++j) {
                const double got = out[i * ldc + j], want = expected[i * ldc + j];
                if (j >= cols) {
                  padding_touched += got != c[i * ldc + j];
                  continue;
                }
                double direct = accumulate ? c[i * ldc + j] : 0.0, scale = std::abs(direct);
                for (std::size_t p = 0; p < terms; ++p) {
                  const auto [x, y] = factors(i, j, p);
                  direct = std::fma(x, y, direct);
                  scale += std::abs(x * y);
                }
                if (direct != want) ++wrong;
                if (fused ? got != want : !(std::abs(got - want) <= 4e-16 * double(terms + 1) * scale)) ++wrong;
              }
            return std::pair{wrong, padding_touched};
          };
          auto out = c, expected = c;
          k.multiply_packed(a.data(), lda, rows, depth, packed.data(), cols, out.data(), ldc, accumulate);
          reference::multiply_packed(a.data(), lda, rows, depth, packed.data(), cols, expected.data(), ldc, accumulate);
          const auto [wrong, padding_touched] = mismatches(out, expected, depth, [&](std::size_t i, std::size_t j, std::size_t p) {
            return std::pair{a[i * lda + p], b[p * ldb + j]};
          });
          CHECK(wrong == 0);
          CHECK(padding_touched == 0);
          // Over selected rows of B (out of order, one twice), A given transposed: At's row p multiplies B's
          // row selected[p].
          std::vector<std::uint32_t> selected;
          for (std::size_t p = depth; p-- > 0;)
            if (p % 3 != 1) selected.push_back(std::uint32_t(p));
          if (depth > 0) selected.push_back(0);
          const std::size_t ldat = rows + 2;
          std::vector<double> at(selected.size() * ldat);
          for (auto& v : at) v = u(rng);
          auto chosen = c, chosen_expected = c;
          k.multiply_packed_selected(at.data(), ldat, rows, selected.data(), selected.size(), packed.data(), depth, cols,
                                     chosen.data(), ldc, accumulate);
          reference::multiply_packed_selected(at.data(), ldat, rows, selected, packed.data(), depth, cols,
                                              chosen_expected.data(), ldc, accumulate);
          const auto [wrong_selected, padding_touched_selected] =
              mismatches(chosen, chosen_expected, selected.size(), [&](std::size_t i, std::size_t j, std::size_t p) {
                return std::pair{at[p * ldat + i], b[selected[p] * ldb + j]};
              });
          CHECK(wrong_selected == 0);
          CHECK(padding_touched_selected == 0);
        }
}

// The single-precision product against its float twin (std::fma in float), over the float tile's remainders
// (16-column panels; tiles of 3 panels, a one-row tile of up to 8): the same sums to the bit on the FMA
// targets, within a bound on SSE2; padding columns of C untouched.
void check_multiply_packed_single(SimdTarget target) {
  std::mt19937_64 rng(19);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const KernelTable& k = kernel_table(target);
  const bool fused = target != SimdTarget::sse2;
  for (std::size_t rows : {0, 1, 2, 7, 8, 9, 17})
    for (std::size_t depth : {0, 1, 3, 64})
      for (std::size_t cols : {1, 5, 16, 17, 31, 48, 49, 97, 128, 130})
        for (bool accumulate : {false, true}) {
          INFO("target " << target_name(target) << ", " << rows << " × " << depth << " by " << depth << " × " << cols
                         << (accumulate ? ", accumulating" : ""));
          const std::size_t lda = depth + 3, ldb = cols + 2, ldc = cols + 5;
          std::vector<float> a(rows * lda), b(depth * ldb), c(rows * ldc);
          for (auto& v : a) v = u(rng);
          for (auto& v : b) v = u(rng);
          for (auto& v : c) v = u(rng);
          std::vector<float> packed(packed_size<float>(depth, cols), std::nanf(""));
          pack_panels(b.data(), ldb, depth, cols, packed.data());
          auto out = c, expected = c;
          k.multiply_packed_single(a.data(), lda, rows, depth, packed.data(), cols, out.data(), ldc, accumulate);
          reference::multiply_packed(a.data(), lda, rows, depth, packed.data(), cols, expected.data(), ldc, accumulate);
          std::size_t wrong = 0, padding_touched = 0;
          for (std::size_t i = 0; i < rows; ++i)
            for (std::size_t j = 0; j < ldc; ++j) {
              const float got = out[i * ldc + j], want = expected[i * ldc + j];
              if (j >= cols) {
                padding_touched += got != c[i * ldc + j];
                continue;
              }
              float direct = accumulate ? c[i * ldc + j] : 0.0f;
              double scale = std::abs(direct);
              for (std::size_t p = 0; p < depth; ++p) {
                direct = std::fma(a[i * lda + p], b[p * ldb + j], direct);
                scale += std::abs(double(a[i * lda + p]) * b[p * ldb + j]);
              }
              if (direct != want) ++wrong;
              if (fused ? got != want : !(std::abs(double(got) - want) <= 2.4e-7 * double(depth + 1) * scale)) ++wrong;
            }
          CHECK(wrong == 0);
          CHECK(padding_touched == 0);
        }
}

// The natural form's quadratic features: every target writes the scalar loop's products to the bit, in both
// precisions, for every range of rows and tail length, and nothing beyond each row's features.
template <class T>
void check_upper_products_in(SimdTarget target) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<T> u(T(-2), T(2));
  const KernelTable& k = kernel_table(target);
  for (std::size_t d : {1, 2, 7, 16, 17, 33})
    for (std::size_t first = 0; first < d; first += 3)
      for (std::size_t last : {first + 1, d})
        for (bool leading : {false, true}) {
          INFO("target " << target_name(target) << ", d " << d << ", rows " << first << " … " << last << (leading ? ", leading" : ""));
          const std::size_t rows = 5, ldx = d + 2;
          std::size_t features = leading ? 1 + d : 0;
          for (std::size_t i = first; i < last; ++i) features += d - i;
          const std::size_t ldo = features + 3;
          std::vector<T> x(rows * ldx);
          for (auto& v : x) v = u(rng);
          std::vector<T> out(rows * ldo, T(7)), expected(rows * ldo, T(7));
          for (std::size_t t = 0; t < rows; ++t) {
            T* p = expected.data() + t * ldo;
            if (leading) {
              *p++ = T(1);
              for (std::size_t i = 0; i < d; ++i) *p++ = x[t * ldx + i];
            }
            for (std::size_t i = first; i < last; ++i)
              for (std::size_t j = i; j < d; ++j) *p++ = x[t * ldx + i] * x[t * ldx + j];
          }
          if constexpr (std::is_same_v<T, double>) k.upper_products(x.data(), ldx, rows, d, first, last, leading, out.data(), ldo);
          else k.upper_products_single(x.data(), ldx, rows, d, first, last, leading, out.data(), ldo);
          CHECK(out == expected);
        }
}
void check_upper_products(SimdTarget target) {
  check_upper_products_in<double>(target);
  check_upper_products_in<float>(target);
}
}  // namespace

AVMAP_FOR_EACH_TARGET("SIMD multiply with a packed right-hand side equals its reference", check_multiply_packed)
AVMAP_FOR_EACH_TARGET("SIMD quadratic features of the natural form equal the scalar products", check_upper_products)
AVMAP_FOR_EACH_TARGET("SIMD single-precision multiply with a packed right-hand side equals its reference",
                      check_multiply_packed_single)
AVMAP_FOR_EACH_TARGET("SIMD log-sum-exp, max, sum and exp equal their references over awkward sizes", check_span_kernels)
AVMAP_FOR_EACH_TARGET("SIMD log-sum-exp of consecutive segments equals its reference", check_log_sum_exp_segments)
AVMAP_FOR_EACH_TARGET("SIMD clamped exp with segment sums equals its reference", check_clamped_exp_sums)
AVMAP_FOR_EACH_TARGET("log-sum-exp edge cases", check_log_sum_exp_edges)
AVMAP_FOR_EACH_TARGET("SIMD max-plus Viterbi step equals its reference", check_max_plus)
