// The SIMD kernels instantiated for avx512 (compiled with its instruction-set flags).
#include "simd_impl.hpp"

namespace avmap::kernels::detail {

#if defined(__AVX512F__)
KernelTable make_table_avx512() noexcept { return Simd<xsimd::avx512f>::table(); }
#else
KernelTable make_table_avx512() noexcept { return KernelTable{}; }
#endif

}  // namespace avmap::kernels::detail
