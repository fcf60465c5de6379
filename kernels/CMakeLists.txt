# Per-architecture translation units of the SIMD kernels: each instantiates
# the kernel templates for one xsimd architecture; kernels/src/simd.cpp
# dispatches at run time to the best one the CPU supports.
add_library(avmap_kernels
  src/simd.cpp
  src/simd_sse2.cpp
  src/simd_avx2.cpp
  src/simd_avx512.cpp
  src/gaussian.cpp
  src/regularize.cpp
  src/block_tridiagonal.cpp
  src/kmeans.cpp
)
# Every build compiles all targets, so that each can be tested where the CPU has it.
set_source_files_properties(src/simd_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set(avmap_avx512_options -mavx512f -mavx512cd -mavx512dq -mavx512bw -mfma -Wno-uninitialized)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND avmap_avx512_options -Wno-maybe-uninitialized)
endif()
set_source_files_properties(src/simd_avx512.cpp PROPERTIES COMPILE_OPTIONS "${avmap_avx512_options}")
target_include_directories(avmap_kernels PUBLIC include)
# xsimd is header-only; take its include path only (Debian's target also asks for xtl).
target_include_directories(avmap_kernels PRIVATE $<TARGET_PROPERTY:xsimd,INTERFACE_INCLUDE_DIRECTORIES>)
target_link_libraries(avmap_kernels PUBLIC Eigen3::Eigen fmt::fmt)
add_library(avmap::kernels ALIAS avmap_kernels)
