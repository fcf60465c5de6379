// The SIMD kernels instantiated for avx2 (compiled with its instruction-set flags).
#include "simd_impl.hpp"

namespace avmap::kernels::detail {

#if defined(__AVX2__)
KernelTable make_table_avx2() noexcept { return Simd<xsimd::fma3<xsimd::avx2>>::table(); }
#else
KernelTable make_table_avx2() noexcept { return KernelTable{}; }
#endif

}  // namespace avmap::kernels::detail
