#!/usr/bin/env bash
# Configures and builds avmap. Usage: scripts/build.sh [native|portable|sanitize] [extra cmake args...]
#   native (default): GCC, -march=native, in build/ (for benchmarks);
#   portable: GCC, baseline x86-64 (SIMD kernels dispatched at run time), in build-portable/;
#   sanitize: clang, portable, AddressSanitizer + UndefinedBehaviorSanitizer (-fno-sanitize-recover),
#     assertions on (Eigen's and avmap's), coverage for libFuzzer, the fuzz harnesses, and no MPI (OpenMPI is not
#     built for the sanitizers; this is also the test of a build without MPI), no Python module (an ASan module
#     would need the sanitizer runtime preloaded into python3); in build-sanitize/.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
flavour=${1:-native}
shift || true
args=()
case "$flavour" in
  native) dir=$root/build; args=(-DCMAKE_BUILD_TYPE=Release -DAVMAP_NATIVE=ON) ;;
  portable) dir=$root/build-portable; args=(-DCMAKE_BUILD_TYPE=Release -DAVMAP_NATIVE=OFF) ;;
  sanitize)
    dir=$root/build-sanitize
    flags="-O1 -gline-tables-only -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all -fsanitize=fuzzer-no-link"
    args=(-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE= "-DCMAKE_CXX_FLAGS=$flags"
          "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined" -DAVMAP_NATIVE=OFF -DAVMAP_BUILD_BENCH=OFF -DAVMAP_FUZZ=ON
          -DAVMAP_MPI=OFF -DAVMAP_PYTHON=OFF) ;;
  *) echo "build.sh: unknown flavour '$flavour' (native, portable or sanitize)" >&2; exit 2 ;;
esac
mkdir -p "$dir"
cmake -S "$root" -B "$dir" "${args[@]}" "$@" > "$dir.configure.log" 2>&1 || { cat "$dir.configure.log"; exit 1; }
cmake --build "$dir" -j "$(nproc)"
