#!/usr/bin/env bash
# The suite again under AddressSanitizer + UndefinedBehaviorSanitizer (GCC, a tree of its own)
# and the libFuzzer harnesses (clang, LAYERSCOPE_FUZZ=ON: every library instrumented for coverage):
#   bash tests/sanitized.sh build SOURCE TREE              the ASan + UBSan tree (tests, no benches)
#   bash tests/sanitized.sh suite SOURCE TREE              ctest in it: the whole suite but the
#                                                          Python module and the package consumer
#   bash tests/sanitized.sh fuzz-build SOURCE TREE         the clang tree of the harnesses
#   bash tests/sanitized.sh fuzz SOURCE TREE NAME SECONDS  one harness on fuzz/run.sh's seeds
# Exit 77 (skipped, with the reason) when clang or its runtimes are not installed (fuzz only).
set -euo pipefail
what=$1 src=$(cd "$2" && pwd) tree=$3  # src absolute: the fuzz runs change directory
skip() { echo "SKIPPED: $*"; exit 77; }
# Optimised, with line tables only (-g1): the sanitizers' reports name every frame's file and
# line, and the trees build in about three quarters of the time full debug information takes.
# Unity builds (each target's files compiled a few at a time as one): the headers' templates
# (CLI11, toml++, fmt, GoogleTest) are instantiated and instrumented once per batch, not per
# file; the libraries and the CLI build in 397 s instead of 567 s under ASan + UBSan.
rel=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -g1 -DNDEBUG"
  "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O2 -g1 -DNDEBUG" -DCMAKE_UNITY_BUILD=ON)
export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$src/tests/lsan.supp:print_suppressions=0
case $what in
build)
  rm -f "$tree/built"
  SECONDS=0
  cmake -S "$src" -B "$tree" -DLAYERSCOPE_SANITIZE=ON -DLAYERSCOPE_WERROR=OFF \
    -DLAYERSCOPE_BUILD_BENCH=OFF -DLAYERSCOPE_PYTHON=OFF "${rel[@]}" >/dev/null
  cmake --build "$tree" -j2 >"$tree/build.log" 2>&1 || { tail -40 "$tree/build.log"; exit 1; }
  touch "$tree/built"
  echo "ASan + UBSan tree built in $SECONDS s" ;;
suite)
  [ -f "$tree/built" ] || { echo "no sanitized tree: sanitized.build failed"; exit 1; }
  SECONDS=0
  # Left to the plain suite: consumer.find_package (it links a consumer of the installed
  # libraries without the sanitizer runtimes) and the CLI cases that repeat whole spreading runs
  # (sweeps, the demo, the LAMMPS deck, kill-and-resume loops): under ASan + UBSan the DEM runs
  # 10–20 times slower, and the engine's code paths are run sanitized by the DEM unit tests and
  # the smaller spreading cases.
  heavy='consumer\.find_package|cli\.(sweep_slurm_cluster|sweep_parallel|sweep_kill_resume'
  heavy+='|sweep_local_jobs|lammps_quick_deck_mpirun|compare_self_identification|demo_writes_tables'
  heavy+='|dem_spread_quick_cohesion|dem_spread_hopper|dem_repose_monotone|dem_calibrate_repose'
  heavy+='|sweep_repose|spread_sigkill_resume'
  heavy+='|concurrent_writers)'
  ctest --test-dir "$tree" --output-on-failure -j2 -E "^($heavy)\$"
  echo "sanitized suite: $SECONDS s" ;;
fuzz-build)
  command -v clang++ >/dev/null || skip "clang is not installed (apt-get install clang libclang-rt-14-dev libomp-dev)"
  probe=$(mktemp -d)
  printf '#include <cstddef>\n#include <cstdint>\nextern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }\n' \
    > "$probe/p.cpp"
  clang++ -fsanitize=fuzzer,address,undefined -fopenmp "$probe/p.cpp" -o "$probe/p" 2>/dev/null \
    || { rm -rf "$probe"; skip "clang cannot link -fsanitize=fuzzer,address,undefined -fopenmp (libclang-rt-14-dev, libomp-dev)"; }
  rm -rf "$probe" "$tree/built"
  SECONDS=0
  CC=clang CXX=clang++ cmake -S "$src" -B "$tree" -DLAYERSCOPE_FUZZ=ON -DLAYERSCOPE_WERROR=OFF \
    -DLAYERSCOPE_BUILD_TESTS=OFF -DLAYERSCOPE_BUILD_BENCH=OFF -DLAYERSCOPE_PYTHON=OFF \
    "${rel[@]}" >/dev/null
  targets=()
  for h in $(grep -E '^[a-z0-9_]+$' "$src/fuzz/harnesses.txt"); do targets+=(--target "fuzz_$h"); done
  cmake --build "$tree" -j2 "${targets[@]}" >"$tree/build.log" 2>&1 || { tail -40 "$tree/build.log"; exit 1; }
  touch "$tree/built"
  echo "fuzz tree built in $SECONDS s" ;;
fuzz)
  [ -f "$tree/built" ] || skip "no fuzz tree (fuzz.build was skipped or failed)"
  # Whole allocation stacks (libhdf5 has no frame pointers), so that the suppressions can name
  # the HDF5 function that leaks; about half the executions per second.
  export ASAN_OPTIONS=$ASAN_OPTIONS:fast_unwind_on_malloc=0
  out=$(mktemp -d)
  trap 'rm -rf "$out"' EXIT
  ONLY=$4 bash "$src/fuzz/run.sh" "$tree" "$5" "$out" ;;
*) echo "usage: sanitized.sh build|suite|fuzz-build|fuzz SOURCE TREE [NAME SECONDS]" >&2; exit 2 ;;
esac
