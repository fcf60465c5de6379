find_package(benchmark REQUIRED)
add_library(avmap_bench_common STATIC gemm_reference.cpp)
target_link_libraries(avmap_bench_common PUBLIC avmap::hmm benchmark::benchmark TBB::tbb)
target_include_directories(avmap_bench_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

add_executable(bench_kernels bench_kernels.cpp)
target_link_libraries(bench_kernels PRIVATE avmap_bench_common avmap::kernels)
add_executable(bench_hmm bench_hmm.cpp)
target_link_libraries(bench_hmm PRIVATE avmap_bench_common avmap::hmm)
