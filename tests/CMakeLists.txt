find_package(Catch2 2 REQUIRED)
include(Catch)

add_library(avmap_test_main STATIC main.cpp)
target_link_libraries(avmap_test_main PUBLIC Catch2::Catch2)

function(avmap_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE avmap_test_main avmap::pipeline avmap::io avmap::features avmap::hmm avmap::kernels PkgConfig::SNDFILE)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE AVMAP_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}/tmp")
  catch_discover_tests(${name})
endfunction()

file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
avmap_test(test_kernels kernels/test_simd.cpp kernels/test_gaussian.cpp kernels/test_regularize.cpp kernels/test_block_tridiagonal.cpp)
avmap_test(test_hmm hmm/test_forward_backward.cpp hmm/test_baum_welch.cpp hmm/test_cross_modal.cpp)
avmap_test(test_features features/test_metrics.cpp features/test_audio_features.cpp features/test_transforms.cpp)
avmap_test(test_io io/test_npy.cpp io/test_model_file.cpp io/test_sequences_file.cpp io/test_mapper_file.cpp io/test_audio.cpp)
avmap_test(test_pipeline pipeline/test_sweep.cpp pipeline/test_synthetic_experiment.cpp pipeline/test_av_model.cpp)

# Tests on the real corpora run when the data folder exists at configure time:
# AVMAP_DATA (environment) or ../shared/data beside the source tree.
if(DEFINED ENV{AVMAP_DATA})
  set(AVMAP_DATA_DIR $ENV{AVMAP_DATA})
else()
  get_filename_component(AVMAP_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
endif()
if(EXISTS "${AVMAP_DATA_DIR}/stem-e2va")
  avmap_test(test_corpus corpus/test_readers.cpp corpus/test_corpus.cpp)
  target_compile_definitions(test_corpus PRIVATE AVMAP_DATA_DIR="${AVMAP_DATA_DIR}")
  add_test(NAME cli_av COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_av.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli_av ${AVMAP_DATA_DIR})
  add_test(NAME cli_formats COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_formats.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli_formats ${AVMAP_DATA_DIR})
  message(STATUS "avmap: corpus tests use ${AVMAP_DATA_DIR}")
else()
  message(STATUS "avmap: no corpus at ${AVMAP_DATA_DIR}; corpus tests are not built")
endif()

add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli)
