#!/usr/bin/env bash
# Recorded cross-check (not a test): the narrow spreading case of fixtures/dem/lammps_narrow.toml
# (5 250 seed particles in a 125 µm periodic width, 12 mm bed, 50 mm/s, 0 and 500 rpm) run by our
# engine and by Debian's LAMMPS (mpirun -np NP lmp, the exported deck) from the same three heaps;
# the layers' mean, variance and coverage compared across engines.
#   bash bench/lammps_statistical.sh [BUILD_DIR] [NP]
# Resumable: runs whose output exists are kept (BENCH_DIR, default /tmp/layerscope-lammps-stat);
# prints the table docs/lammps.md records and writes it to $BENCH_DIR/summary.md.
set -euo pipefail
build=$(cd "${1:-build}" && pwd)
np=${2:-2}
here=$(cd "$(dirname "$0")/.." && pwd)
dir=${BENCH_DIR:-/tmp/layerscope-lammps-stat}
mkdir -p "$dir" && cd "$dir"
ls=$build/cli/layerscope
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
command -v lmp >/dev/null || { echo "lmp (Debian's lammps) is not installed" >&2; exit 1; }
for rpm in 0 500; do
  { cat "$here/fixtures/dem/lammps_narrow.toml"; printf '\n[spreader]\nrpm = %s\n' "$rpm"; } > "cfg_$rpm.toml"
done
elapsed() { echo "$(($(date +%s) - $1)) s"; }
for s in 1 2 3; do
  for rpm in 0 500; do
    if [ ! -f "ours_${s}_$rpm.h5" ]; then
      t=$(date +%s)
      "$ls" dem spread -c "cfg_$rpm.toml" --seed "$s" --heap "heap_$s.h5" -o "ours_${s}_$rpm.h5" \
        --checkpoint-minutes 5 $( [ -f "ours_${s}_$rpm.h5.checkpoint.h5" ] && echo --resume ) \
        2> "ours_${s}_$rpm.log"
      echo "ours heap $s, $rpm rpm: $(elapsed "$t")" | tee -a times.txt
    fi
    if [ ! -f "lmp_${s}_$rpm/lammps_layer.h5" ]; then
      t=$(date +%s)
      "$ls" dem export-lammps -c "cfg_$rpm.toml" --heap "heap_$s.h5" -o "lmp_${s}_$rpm" --force \
        > "lmp_${s}_$rpm.export.log"
      NP=$np LAYERSCOPE=$ls sh "lmp_${s}_$rpm/run.sh" > "lmp_${s}_$rpm.log" 2>&1
      echo "LAMMPS heap $s, $rpm rpm (-np $np): $(elapsed "$t")" | tee -a times.txt
    fi
  done
done
/usr/bin/python3 - "$ls" <<'PY' | tee summary.md
import json, subprocess, sys
import numpy as np
ls = sys.argv[1]
def stats(path):
    m = json.loads(subprocess.run([ls, "metrics", "--json", path], check=True,
                                  capture_output=True, text=True).stdout)
    m = m["layers"][0]
    return m["mean_um"], m["variance_um2"], m["coverage"]
print("| rpm | engine | mean depth (µm), 3 heaps | variance (µm²) | coverage |")
print("|---|---|---|---|---|")
verdict = []
for rpm in (0, 500):
    rows = {}
    for eng, f in (("layerscope", "ours_{s}_%d.h5"), ("LAMMPS", "lmp_{s}_%d/lammps_layer.h5")):
        v = np.array([stats((f % rpm).format(s=s)) for s in (1, 2, 3)])
        rows[eng] = v
        cell = lambda k: "%s → %.2f ± %.2f" % (", ".join("%.3g" % x for x in v[:, k]), v[:, k].mean(), v[:, k].std(ddof=1))
        print("| %d | %s | %s | %s | %s |" % (rpm, eng, cell(0), cell(1), cell(2)))
    for k, name in enumerate(("mean", "variance", "coverage")):
        a, b = rows["layerscope"][:, k], rows["LAMMPS"][:, k]
        spread = max(np.ptp(a), np.ptp(b))
        verdict.append("%d rpm %s: |Δ of means| = %.3g, spread across heaps %.3g: %s" % (
            rpm, name, abs(a.mean() - b.mean()), spread,
            "within" if abs(a.mean() - b.mean()) <= spread else "OUTSIDE"))
print()
for v in verdict:
    print("- " + v)
PY
