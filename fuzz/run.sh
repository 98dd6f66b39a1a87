#!/usr/bin/env bash
# Runs every libFuzzer harness for SECONDS each (default 30) on seed corpora made from fixtures/,
# under -rss_limit_mb=1024 -timeout=5 (for the HDF5 readers, no limit on one malloc's size:
# below). An input that crashes, leaks, times out or needs more memory is a finding: libFuzzer
# keeps it as crash-*/leak-*/timeout-*/oom-* in DIR and goes on (-fork=1 -ignore_*), and at the
# end each one is run alone and fuzz/classify.py says whose it is. A read fault or a hang inside
# Debian's HDF5 is listed as HDF5's; any other finding fails the run.
# The build: CC=clang CXX=clang++ cmake -S . -B build-fuzz -DLAYERSCOPE_FUZZ=ON -DLAYERSCOPE_WERROR=OFF \
#   -DLAYERSCOPE_BUILD_TESTS=OFF -DLAYERSCOPE_BUILD_BENCH=OFF -DLAYERSCOPE_PYTHON=OFF \
#   -DCMAKE_BUILD_TYPE=RelWithDebInfo && cmake --build build-fuzz -j2
#   bash fuzz/run.sh BUILD_DIR [SECONDS] [DIR]     e.g. bash fuzz/run.sh build-fuzz 600 /tmp/fz
# ONLY="stack configs" runs those harnesses only.
set -euo pipefail
build=$(cd "${1:?usage: fuzz/run.sh BUILD_DIR [SECONDS] [DIR]}" && pwd)  # absolute: the runs change directory
secs=${2:-30}
out=${3:-$(mktemp -d)}
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
# Run alone (not from tests/sanitized.sh): the same sanitizer options, with whole allocation
# stacks so that tests/lsan.supp can name HDF5's own leak.
asan=detect_leaks=1:allocator_may_return_null=1:fast_unwind_on_malloc=0
export ASAN_OPTIONS=${ASAN_OPTIONS:-$asan}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$here/tests/lsan.supp:print_suppressions=0}
seed() {  # seed DIR FILE...: a corpus of the given files
  mkdir -p "$out/corpus/$1"; shift_dir=$1; shift
  for f in "$@"; do
    [ -f "$f" ] || { echo "fuzz/run.sh: seed $f is missing" >&2; exit 2; }
    cp "$f" "$out/corpus/$shift_dir/"
  done
}
seed tiff_map "$here/fixtures/maps/ti64_layer_1.tif"
seed h5_layers "$here/fixtures/maps/ti64_set.h5"
seed checkpoint "$here/fixtures/dem/settle.checkpoint.h5"
seed configs "$here"/fixtures/xray/*.toml "$here"/fixtures/dem/*.toml "$here"/fixtures/studies/*.toml
mkdir -p "$out/corpus/particles"
printf 'ITEM: UNITS\nsi\nITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp ff\n0 1e-3\n0 1e-3\n0 1e-3\nITEM: ATOMS id x y z radius vx vy vz\n1 5e-4 5e-4 2e-5 1.5e-5 0 0 0\n' \
  > "$out/corpus/particles/one.dump"
printf 'x,y,z,r\n1e-4,1e-4,2e-5,1.5e-5\n' > "$out/corpus/particles/one.csv"
mkdir -p "$out/corpus/lammps_data" "$out/corpus/stack"
printf 'seed\n\n1 atoms\n1 atom types\n\n0 1e-3 xlo xhi\n0 1e-3 ylo yhi\n0 1e-3 zlo zhi\n\nAtoms # sphere\n\n1 1 3e-5 4430 5e-4 5e-4 2e-5\n\nVelocities\n\n1 0 0 0 0 0 0\n' \
  > "$out/corpus/lammps_data/one.data"
/usr/bin/python3 - "$out/corpus/stack/frames.tif" "$out/corpus/h5_layers/particles.h5" <<'PY'
import sys, h5py, numpy as np, tifffile
tifffile.imwrite(sys.argv[1], np.random.default_rng(1).integers(900, 1100, (3, 16, 16)).astype(np.uint16))
with h5py.File(sys.argv[2], "w") as f:  # a particle state with one snapshot
    for g in ("particles", "snapshots/00000"):
        for c in ("x", "y", "z", "radius", "vx", "vy", "vz"):
            f[g + "/" + c] = np.full(2, 2e-5)
        f[g].attrs["time_s"] = 0.5
    f["particles"].attrs["period_y_m"] = 1e-3
PY
status=0
for h in ${ONLY:-$(grep -E '^[a-z0-9_]+$' "$here/fuzz/harnesses.txt")}; do
  mkdir -p "$out/$h"
  echo "== fuzz_$h for ${secs} s"
  # HDF5 allocates its metadata's buffers from sizes a damaged header claims (a 3.4 GiB local heap
  # in a 10 kB file) and fails cleanly when the read then runs past the file's end. For the HDF5
  # readers the size of one malloc is therefore not a finding; memory used still is
  # (-rss_limit_mb), and so are our own readers' unchecked sizes: std::vector zero-fills what it
  # gets, or throws std::bad_alloc, which the harness does not accept.
  limits=(-rss_limit_mb=1024)
  case $h in h5_layers | checkpoint) limits+=(-malloc_limit_mb=1048576) ;; esac
  limits+=(-timeout=5)
  rc=0
  (cd "$out/$h" && "$build/fuzz/fuzz_$h" -fork=1 -ignore_crashes=1 -ignore_ooms=1 \
    -ignore_timeouts=1 -max_total_time="$secs" "${limits[@]}" "$out/corpus/$h" \
    >"$out/$h/log" 2>&1) || rc=$?
  grep -E "^#[0-9]+: cov" "$out/$h/log" | tail -1 || true
  found=0
  for f in "$out/$h"/crash-* "$out/$h"/leak-* "$out/$h"/timeout-* "$out/$h"/oom-*; do
    [ -f "$f" ] && [ "${f%.report}" = "$f" ] || continue
    found=1
    (cd "$out/$h" && "$build/fuzz/fuzz_$h" "${limits[@]}" "$f" >"$f.report" 2>&1) || true
    if verdict=$(/usr/bin/python3 "$here/fuzz/classify.py" "$f.report"); then
      echo "  $(basename "$f"): $verdict"
    else
      status=1
      echo "  $(basename "$f"): $verdict"
      grep -m 20 -E "ERROR|SUMMARY|^ +#[0-9] " "$f.report" || true
    fi
  done
  # In fork mode libFuzzer exits with its last job's status, a kept finding's too: a failure
  # with no finding kept is one of the run itself.
  if [ "$rc" -ne 0 ] && [ "$found" -eq 0 ]; then
    status=1
    tail -30 "$out/$h/log"
  fi
done
echo "findings and logs in $out"
exit $status
