# libFuzzer harnesses (clang only): configure with AVMAP_FUZZ=ON in a build
# whose libraries carry -fsanitize=fuzzer-no-link,address,undefined
# (scripts/test.sh's sanitize flavour does). Each harness runs briefly under
# ctest on a copy of its seed corpus; scripts/fuzz.sh runs them for longer.
set(AVMAP_FUZZ_SECONDS 10 CACHE STRING "Seconds each fuzzer runs under ctest")
set(avmap_fuzzers fuzz_npy fuzz_npz fuzz_sequences fuzz_manifest fuzz_motion_text fuzz_mat fuzz_feature_cache)
foreach(name IN LISTS avmap_fuzzers)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE avmap::pipeline avmap::io)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_test(NAME ${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh $<TARGET_FILE:${name}> ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
                   ${CMAKE_CURRENT_BINARY_DIR}/work/${name} ${AVMAP_FUZZ_SECONDS})
endforeach()
