find_package(Catch2 2 REQUIRED)
include(Catch)

add_library(avmap_test_main STATIC main.cpp)
target_include_directories(avmap_test_main PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(avmap_test_main PUBLIC Catch2::Catch2)

function(avmap_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE avmap_test_main avmap::pipeline avmap::io avmap::features avmap::hmm avmap::kernels PkgConfig::SNDFILE)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE AVMAP_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}/tmp")
  set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  # Exit status 77 is a skip (tests/main.cpp), reported as such by ctest.
  # --warn NoTests: a name that matches no test case fails instead of passing empty.
  catch_discover_tests(${name} EXTRA_ARGS --warn NoTests PROPERTIES SKIP_RETURN_CODE 77)
endfunction()

file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
avmap_test(test_kernels kernels/test_simd.cpp kernels/test_gaussian.cpp kernels/test_regularize.cpp kernels/test_block_tridiagonal.cpp)
avmap_test(test_hmm hmm/test_forward_backward.cpp hmm/test_baum_welch.cpp hmm/test_cross_modal.cpp hmm/test_streaming.cpp hmm/test_cmllr.cpp hmm/test_map_adaptation.cpp hmm/test_mllr.cpp)
avmap_test(test_features features/test_metrics.cpp features/test_audio_features.cpp features/test_transforms.cpp features/test_vtln.cpp)
avmap_test(test_io io/test_npy.cpp io/test_model_file.cpp io/test_sequences_file.cpp io/test_mapper_file.cpp io/test_audio.cpp io/test_hostile_files.cpp)
target_link_libraries(test_io PRIVATE PkgConfig::LIBZIP ZLIB::ZLIB)
avmap_test(test_pipeline pipeline/test_sweep.cpp pipeline/test_synthetic_experiment.cpp pipeline/test_av_model.cpp pipeline/test_dataset.cpp pipeline/test_render.cpp pipeline/test_stream.cpp pipeline/test_speaker_normalization.cpp pipeline/test_speaker_adaptive_training.cpp pipeline/test_vtln_training.cpp)

# Tests on the real corpora are always built and registered; without the data
# folder they report Skipped (exit status 77), never Passed. The folder is
# AVMAP_DATA_DIR (cache), else AVMAP_DATA (environment), else ../shared/data
# beside the source tree.
if(NOT AVMAP_DATA_DIR)
  if(DEFINED ENV{AVMAP_DATA})
    set(AVMAP_DATA_DIR $ENV{AVMAP_DATA})
  else()
    get_filename_component(AVMAP_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
  endif()
endif()
if(EXISTS "${AVMAP_DATA_DIR}/stem-e2va")
  message(STATUS "avmap: corpus tests use ${AVMAP_DATA_DIR}")
else()
  message(STATUS "avmap: no corpus at ${AVMAP_DATA_DIR}; the corpus tests will report Skipped")
endif()
avmap_test(test_corpus corpus/test_readers.cpp corpus/test_corpus.cpp)
target_compile_definitions(test_corpus PRIVATE AVMAP_DATA_DIR="${AVMAP_DATA_DIR}")
set(avmap_data_tests cli_av cli_render cli_stream cli_formats readme_manifests readme)
add_test(NAME cli_av COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_av.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli_av ${AVMAP_DATA_DIR})
add_test(NAME cli_render COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_render.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli_render ${AVMAP_DATA_DIR})
add_test(NAME cli_stream COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_stream.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli_stream ${AVMAP_DATA_DIR})
add_test(NAME cli_formats COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_formats.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli_formats ${AVMAP_DATA_DIR})
add_test(NAME readme_manifests COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_readme_manifests.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/readme_manifests ${AVMAP_DATA_DIR} ${PROJECT_SOURCE_DIR}/README.md)
# Every shell and Python block of the README, in order, on the data folder (issue 24).
add_test(NAME readme COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_readme.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/readme ${AVMAP_DATA_DIR} ${PROJECT_SOURCE_DIR}/README.md ${CMAKE_BINARY_DIR}/python)
if(AVMAP_MPI)
  add_test(NAME mpi_corpus COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_mpi_corpus.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/mpi_corpus ${AVMAP_DATA_DIR})
  list(APPEND avmap_data_tests mpi_corpus)
endif()
set_tests_properties(${avmap_data_tests} PROPERTIES SKIP_RETURN_CODE 77)

# Distributed training (mpirun on localhost) in an MPI build; the refusal to run as several processes in a build without.
if(AVMAP_MPI)
  add_test(NAME mpi COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_mpi.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/mpi)
  # They start several processes each; they run beside the others (oversubscribed), which they tolerate.
else()
  add_test(NAME no_mpi COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_no_mpi.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/no_mpi)
endif()

add_test(NAME cli_hostile COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_hostile.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli_hostile)
add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli)
# A result script writes where AVMAP_OUT says, and leaves the repository's results as they are (issue 24).
add_test(NAME results_out COMMAND bash -c "before=$(cd '${PROJECT_SOURCE_DIR}/results/synthetic' && cat * | sha256sum) && rm -rf '${CMAKE_CURRENT_BINARY_DIR}/tmp/results_out' && AVMAP_BUILD='${CMAKE_BINARY_DIR}' AVMAP_OUT='${CMAKE_CURRENT_BINARY_DIR}/tmp/results_out' bash '${PROJECT_SOURCE_DIR}/results/synthetic/run.sh' > /dev/null && [ -s '${CMAKE_CURRENT_BINARY_DIR}/tmp/results_out/table.md' ] && [ \"$before\" = \"$(cd '${PROJECT_SOURCE_DIR}/results/synthetic' && cat * | sha256sum)\" ]")
add_test(NAME cli_newcomer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_newcomer.sh $<TARGET_FILE:avmap> ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli_newcomer)
# `cmake --install` puts the CLI in <prefix>/bin (component cli), and it runs from there.
add_test(NAME cli_install COMMAND bash -c "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/tmp/prefix' && '${CMAKE_COMMAND}' --install '${CMAKE_BINARY_DIR}' --component cli --prefix '${CMAKE_CURRENT_BINARY_DIR}/tmp/prefix' > /dev/null && '${CMAKE_CURRENT_BINARY_DIR}/tmp/prefix/${CMAKE_INSTALL_BINDIR}/avmap' --version | grep -qx 'avmap ${PROJECT_VERSION}'")

# The Python package (issue 11): pytest on build/python, against the CLI built beside it.
if(AVMAP_PYTHON)
  add_test(NAME python COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python
                           --ignore=${CMAKE_CURRENT_SOURCE_DIR}/python/corpus --ignore=${CMAKE_CURRENT_SOURCE_DIR}/python/peer)
  set_tests_properties(python PROPERTIES ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;AVMAP_BINARY=$<TARGET_FILE:avmap>")
endif()
# avmap.hmm against hmmlearn 0.3.3 itself (issue 25): the peer's package from AVMAP_PEERS_DIR (default
# ../shared/peers), with Debian's scikit-learn; Skipped where either is missing.
if(AVMAP_PYTHON)
  if(NOT AVMAP_PEERS_DIR)
    get_filename_component(AVMAP_PEERS_DIR "${PROJECT_SOURCE_DIR}/../shared/peers" ABSOLUTE)
  endif()
  add_test(NAME peer_hmmlearn COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python/peer/run_parity.sh ${Python_EXECUTABLE}
                                      ${CMAKE_BINARY_DIR}/python ${AVMAP_PEERS_DIR}/hmmlearn-0.3.3 ${CMAKE_CURRENT_SOURCE_DIR}/python/peer
                                      ${CMAKE_CURRENT_BINARY_DIR}/tmp/peer_hmmlearn)
  set_tests_properties(peer_hmmlearn PROPERTIES SKIP_RETURN_CODE 77 LABELS peer)
endif()
if(AVMAP_PYTHON)
  add_test(NAME python_venv COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python/test_venv.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                                    ${Python_EXECUTABLE} ${PROJECT_VERSION} ${CMAKE_CURRENT_BINARY_DIR}/tmp/python_venv)
endif()
if(AVMAP_PYTHON)
  add_test(NAME python_install COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python/test_install.sh ${CMAKE_BINARY_DIR} ${Python_EXECUTABLE}
                                       ${CMAKE_CURRENT_BINARY_DIR}/tmp/python_install)
endif()
if(AVMAP_PYTHON)
  add_test(NAME python_corpus COMMAND bash -c "[ -d '${AVMAP_DATA_DIR}/stem-e2va' ] || { echo 'SKIPPED: no corpora at ${AVMAP_DATA_DIR}'; exit 77; }; exec '${Python_EXECUTABLE}' -m pytest -q -p no:cacheprovider '${CMAKE_CURRENT_SOURCE_DIR}/python/corpus'")
  set_tests_properties(python_corpus PROPERTIES SKIP_RETURN_CODE 77
                       ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;AVMAP_BINARY=$<TARGET_FILE:avmap>;AVMAP_DATA_DIR=${AVMAP_DATA_DIR}")
endif()
# The live page (issue 29): python3 -m avmap.serve and its page in Debian's chromium, driven by playwright-core, with a
# fake microphone; serial, so that the fake capture keeps real time on a loaded machine. Skipped (77) where chromium, node
# or playwright-core is missing (scripts/install-deps.sh --tests installs them) or without the corpora.
if(AVMAP_PYTHON)
  add_test(NAME serve_browser COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_live_page.sh $<TARGET_FILE:avmap>
                                      ${CMAKE_CURRENT_BINARY_DIR}/tmp/serve_browser ${AVMAP_DATA_DIR} ${CMAKE_BINARY_DIR}/python)
  set_tests_properties(serve_browser PROPERTIES SKIP_RETURN_CODE 77 RUN_SERIAL TRUE TIMEOUT 300)
endif()
