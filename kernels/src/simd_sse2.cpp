// The SIMD kernels instantiated for sse2 (compiled with its instruction-set flags).
#include "simd_impl.hpp"

namespace avmap::kernels::detail {

#if defined(__SSE2__)
KernelTable make_table_sse2() noexcept { return Simd<xsimd::sse2>::table(); }
#else
KernelTable make_table_sse2() noexcept { return KernelTable{}; }
#endif

}  // namespace avmap::kernels::detail
