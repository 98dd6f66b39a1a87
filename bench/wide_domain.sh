#!/usr/bin/env bash
# Benchmark (not a test) of the seed case four times as wide (bench/configs/seed_wide_4mm.toml:
# 4 mm periodic width, 168 000 particles, the 12 mm bed) on the machine's threads (default 2),
# beside the 1 mm seed case:
#   bash bench/wide_domain.sh [BUILD_DIR] [MINUTES_5MM]
# 1. the wide heap settled (kept in $BENCH_DIR/wide_heap.h5) and the whole 50 mm/s run, with the
#    peak RSS from /usr/bin/time;
# 2. the wide 5 mm/s run from that heap for MINUTES_5MM of wall time (default 10), stopped at a
#    checkpoint (`layerscope dem spread ... --resume` finishes it), and the whole run projected
#    from that measured stretch;
# 3. the 1 mm seed case at 50 mm/s (its own heap) and `layerscope report` of both layers, whose
#    psd_bands.csv gives the frequency band each layer's spectrum resolves.
# Prints wall times, the time split, particle-steps/s and peak RSS / N; each step is skipped when
# its output exists, so a stopped script is resumed by running it again.
set -euo pipefail
build=$(cd "${1:-build}" && pwd)
minutes_5=${2:-10}
here=$(cd "$(dirname "$0")" && pwd)
cfg=$here/configs/seed_wide_4mm.toml
ls=$build/cli/layerscope
dir=${BENCH_DIR:-/tmp/layerscope-wide-bench}
mkdir -p "$dir"
cd "$dir"
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}

run_timed() {  # name, then the spread arguments; the exit status is kept in <name>.rc
  local name=$1
  shift
  set +e
  /usr/bin/time -f "%M %e" -o "$name.time" "$ls" dem spread "$@" 2> "$name.log"
  echo $? > "$name.rc"
  set -e
}

[ -f wide_50mm_s.h5 ] || run_timed wide_50 -c "$cfg" --heap wide_heap.h5 -o wide_50mm_s.h5 \
  --checkpoint-minutes 10
[ -f wide_5mm_s.h5.checkpoint.h5 ] || [ -f wide_5mm_s.h5 ] ||
  run_timed wide_5 -c "$cfg" --traverse-mm-s 5 --heap wide_heap.h5 -o wide_5mm_s.h5 \
    --checkpoint-minutes 1000 --walltime-minutes "$minutes_5"
[ -f seed_50mm_s.h5 ] || run_timed seed_50 --preset seed --heap seed_heap.h5 -o seed_50mm_s.h5 > /dev/null
cat > layers.toml <<'TOML'
[study]
title = "The seed case at 50 mm/s, 4 mm and 1 mm wide"

[[layers]]
file = "wide_50mm_s.h5"
layer = "dem"
label = "width_4mm"
group = "4 mm"

[[layers]]
file = "seed_50mm_s.h5"
layer = "dem"
label = "width_1mm"
group = "1 mm"
TOML
[ -d report ] || "$ls" -q report layers.toml -o report > /dev/null

/usr/bin/python3 - <<'PY'
import csv, h5py

def whole(name, h5):
    rss_kb, wall = open(name + ".time").read().split()[-2:]
    r = h5py.File(h5)["run"].attrs
    n = r["particles_initial"]
    split = {k: r[f"time_{k}_s"] for k in ("pairs", "gather_walls", "integration", "neighbours")}
    busy = sum(split.values())
    print(f"{h5}: {n:.0f} particles, {wall} s wall ({float(wall) / 60:.1f} min), "
          f"settling {r['settle_steps']:.0f} steps, spreading {r['spread_steps']:.0f} steps at "
          f"dt {r['dt_s'] * 1e6:.4g} us, {r['particle_steps_per_s']:.3g} particle-steps/s")
    print("  split: " + ", ".join(f"{k} {v:.0f} s ({100 * v / busy:.1f} %)" for k, v in split.items())
          + f"; {r['neighbour_builds']:.0f} builds, {r['plan_resplits']:.0f} re-splits, "
          f"{r['particles_lost']:.0f} lost")
    print(f"  peak RSS {int(rss_kb) / 1024:.0f} MiB = {int(rss_kb) * 1024 / n:.0f} bytes per particle; "
          f"layer: {r['particles_in_bed']:.0f} particles on the bed, {r['particles_in_heap']:.0f} in the heap")

whole("wide_50", "wide_50mm_s.h5")
whole("seed_50", "seed_50mm_s.h5")

# The 5 mm/s stretch: the spreading steps done in the invocation's wall time, less settling
# (none: the heap is reused), projected to the whole traverse plus ~10 ms to rest.
c = h5py.File("wide_5mm_s.h5.checkpoint.h5")
wall = float(open("wide_5.time").read().split()[-1])
steps, dt = c.attrs["step"], c.attrs["dt_s"]
x0 = c["scenario"].attrs["spreader_start_x_m"]
total_steps = ((12e-3 - x0) / 5e-3 + 0.01) / dt
n = h5py.File("wide_heap.h5")["particles/x"].shape[0]
rate = steps / wall
print(f"wide 5 mm/s stretch: {steps:.0f} of {total_steps:.3g} steps in {wall:.0f} s = {rate:.1f} steps/s, "
      f"{rate * n:.3g} particle-steps/s; projected whole run {total_steps / rate / 3600:.2f} h "
      f"(from this stretch)")

print("resolved PSD bands (report/psd_bands.csv):")
rows = list(csv.reader(l for l in open("report/psd_bands.csv") if not l.startswith("#")))
for r in rows[1:]:
    print("  " + ", ".join(f"{k} {v}" for k, v in zip(rows[0], r)))
PY
