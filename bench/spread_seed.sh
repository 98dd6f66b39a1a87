#!/usr/bin/env bash
# Benchmark (not a test) of the seed paper's 50 mm/s, 0 rpm case with the embedded DEM:
# 42 000 Ti-6Al-4V particles, 12 mm bed, 1 mm width, γ = 0.1 mJ/m², 2 threads.
#   bash bench/spread_seed.sh [BUILD_DIR] [MINUTES]
# Settles the heap (kept in $BENCH_DIR/seed_heap.h5 and reused by later runs), then spreads until
# MINUTES of wall time are used (default 14, settling included; --walltime-minutes writes a
# checkpoint, so `layerscope dem spread ... --resume` can finish the run), and projects the wall
# time of the whole 50 mm/s run and of the 5 mm/s runs from the measured throughput.
set -euo pipefail
build=${1:-build}
minutes=${2:-14}
dir=${BENCH_DIR:-/tmp/layerscope-spread-bench}
mkdir -p "$dir"
ls=$build/cli/layerscope
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
out=$dir/seed_50mm_s.h5
rm -f "$out" "$out.checkpoint.h5"
heap_existed=no; [ -f "$dir/seed_heap.h5" ] && heap_existed=yes
start=$(date +%s.%N)
set +e
"$ls" dem spread --preset seed --heap "$dir/seed_heap.h5" -o "$out" --walltime-minutes "$minutes" \
  --checkpoint-minutes 1000 2> "$dir/log.txt"
rc=$?
set -e
end=$(date +%s.%N)
tail -3 "$dir/log.txt"
/usr/bin/python3 - "$out" "$dir/seed_heap.h5" "$rc" "$start" "$end" "$heap_existed" <<'PY'
import sys, h5py
out, heap, rc, t0, t1, heap_existed = sys.argv[1:]
wall = float(t1) - float(t0)
h = h5py.File(heap)
n = h["particles/x"].shape[0]
settle_t = h.attrs["settle_time_s"]
if rc == "0":
    f = h5py.File(out); r = f["run"].attrs
    print(f"complete run: {r['spread_steps']:.0f} steps, {r['wall_time_s']:.0f} s, "
          f"{r['particle_steps_per_s']:.3g} particle-steps/s")
    sys.exit(0)
c = h5py.File(out + ".checkpoint.h5")
t = c.attrs["time_s"]; dt = c.attrs["dt_s"]; steps = c.attrs["step"]
phase = c["scenario"].attrs["phase"]
x0 = c["scenario"].attrs["spreader_start_x_m"]
t_end = c["scenario"].attrs["spread_end_s"]
settle_steps = c["scenario"].attrs["settle_steps"] if heap_existed == "no" else 0
spread_steps_done = steps if phase == "spread" else 0
# Throughput over the whole invocation (settling included when it happened here).
ps = (settle_steps + spread_steps_done) * n
rate = ps / wall
total_50 = t_end + 0.01            # traverse to the parked roller + ~10 ms to rest
total_5 = (12e-3 - x0) / 5e-3 + 0.01
steps_50, steps_5 = total_50 / dt, total_5 / dt
print(f"{n} particles, dt {dt*1e6:.4g} us, heap settled in {settle_t*1e3:.1f} ms "
      f"({'reused' if heap_existed == 'yes' else 'this run'})")
print(f"measured: {wall:.0f} s wall, spreading reached t = {t*1e3:.1f} ms of {total_50*1e3:.0f} ms; "
      f"{rate:.3g} particle-steps/s on the machine's threads")
print(f"projected 50 mm/s run: {steps_50:.3g} steps, {steps_50*n/rate/3600:.2f} h of spreading")
print(f"projected 5 mm/s run: {steps_5:.3g} steps, {steps_5*n/rate/3600:.1f} h at the same throughput")
PY
