# avmap: cross-modal HMM audio-to-visual mapping (Fu et al., IEEE Trans. Multimedia 2005).
#
# Dependency list (one way only; a folder may use the ones to its right):
#   apps     -> pipeline io features hmm kernels   (the avmap command line; no library logic)
#   bench    -> pipeline io features hmm kernels
#   tests    -> pipeline io features hmm kernels
#   pipeline -> io features hmm kernels   (corpora and manifests, datasets, feature cache, the
#                                         audio-visual model bundle, sweeps, the synthetic
#                                         experiment: the only layer that orchestrates; oneTBB)
#   io       -> features hmm kernels      (file formats only: npy/npz, audio, motion, model,
#                                         mapper and transform files, sequence files, atomic
#                                         writes; libzip, libsndfile, soxr, matio)
#   features -> kernels                   (front-end, transforms, metrics, synthetic data)
#   hmm      -> kernels                   (GMM-HMM engine and mappers; oneTBB)
#   kernels  ->                           (numeric building blocks; Eigen, xsimd)
#
#   kernels -> {io, hmm, features} -> pipeline -> apps
cmake_minimum_required(VERSION 3.20)
project(avmap VERSION 0.1.0 LANGUAGES CXX)
include(GNUInstallDirs)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# AVMAP_NATIVE=ON: everything compiled for this machine (-march=native), for
# benchmarking. OFF: a portable x86-64 build; the SIMD kernels are still
# compiled for SSE2, AVX2+FMA and AVX-512 and chosen at run time.
option(AVMAP_NATIVE "Compile for the build machine (-march=native)" ON)
option(AVMAP_BUILD_TESTS "Build the Catch2 test suite" ON)
option(AVMAP_BUILD_BENCH "Build the Google Benchmark programs" ON)
# AVMAP_FUZZ=ON: the libFuzzer harnesses of tests/fuzz (clang; the libraries
# should carry -fsanitize=fuzzer-no-link, as scripts/build.sh sanitize does).
option(AVMAP_FUZZ "Build the libFuzzer harnesses (clang)" OFF)
# AVMAP_MPI=ON: distributed Baum-Welch, train and sweep under mpirun (OpenMPI,
# libopenmpi-dev). OFF: one process; launched by mpirun, avmap says so and stops.
option(AVMAP_MPI "Distributed training and sweeps with MPI" ON)
# AVMAP_PYTHON=ON: the Python package (pybind11-dev, python3-dev, python3-numpy) in build/python.
option(AVMAP_PYTHON "Build the Python package avmap (pybind11)" ON)
if(AVMAP_PYTHON)
  # The libraries go into the extension module too.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

if(AVMAP_NATIVE)
  add_compile_options(-march=native)
endif()
# -Wno-maybe-uninitialized: GCC 12 false positives inside its own AVX-512 intrinsic headers.
# -Wno-subobject-linkage: in a unity translation unit GCC takes each .cpp for an included header and
# warns about a class of that file holding one of its anonymous-namespace types; the unit is one file.
add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-missing-field-initializers)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-maybe-uninitialized -Wno-subobject-linkage)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(xsimd REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SOXR REQUIRED IMPORTED_TARGET soxr)
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)
if(AVMAP_MPI)
  find_package(MPI COMPONENTS CXX)
  if(NOT MPI_CXX_FOUND)
    message(FATAL_ERROR "avmap: AVMAP_MPI is ON but no MPI was found (install libopenmpi-dev, or configure with -DAVMAP_MPI=OFF)")
  endif()
endif()

add_subdirectory(kernels)
add_subdirectory(hmm)
add_subdirectory(features)
add_subdirectory(io)
add_subdirectory(pipeline)
add_subdirectory(apps)
if(AVMAP_PYTHON)
  # Debian's interpreter (the one python3-numpy is for), whatever else is first on PATH.
  if(NOT Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 CONFIG)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "avmap: AVMAP_PYTHON is ON but pybind11 was not found (install pybind11-dev, or configure with -DAVMAP_PYTHON=OFF)")
  endif()
  add_subdirectory(python)
endif()

if(AVMAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  if(AVMAP_FUZZ)
    if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
      message(FATAL_ERROR "AVMAP_FUZZ needs clang (libFuzzer); this is ${CMAKE_CXX_COMPILER_ID}")
    endif()
    add_subdirectory(tests/fuzz)
  endif()
endif()
if(AVMAP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
