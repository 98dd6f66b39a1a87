#!/usr/bin/env bash
# Recorded result (not a test): the surface energy whose box-collapse angle of repose matches the
# seed's Table 1 Hall-funnel angle for its 15–45 µm Ti-6Al-4V (35.6°, σ taken as 1°), with the
# angles at a few surface energies beside it.
#   bash bench/repose_calibration.sh [BUILD_DIR]     (results in $BENCH_DIR, default /tmp/layerscope-repose)
set -euo pipefail
build=$(cd "${1:-build}" && pwd)
here=$(cd "$(dirname "$0")/.." && pwd)
dir=${BENCH_DIR:-/tmp/layerscope-repose}
mkdir -p "$dir" && cd "$dir"
ls=$build/cli/layerscope
cfg=$here/fixtures/dem/repose_seed.toml
for g in 0 0.02 0.04 0.08 0.16; do
  [ -f "angle_$g.json" ] || "$ls" dem repose -c "$cfg" --surface-energy-mj-m2 "$g" -o "angle_$g.h5" --force --json > "angle_$g.json"
  /usr/bin/python3 -c "import json; j = json.load(open('angle_$g.json')); print('γ = $g mJ/m²: %.2f° ± %.2f°' % (j['angle_deg'], j['spread_deg']))"
done
[ -f calibration.json ] || "$ls" dem calibrate-repose -c "$cfg" --target-deg 35.6 --sigma-deg 1 \
  --range 0.01,0.32 --steps 6 --seeds 4 -o calibration.json --force
/usr/bin/python3 -c "
import json; c = json.load(open('calibration.json'))
print('calibrated: %.4g mJ/m², 68 %% %.4g … %.4g, 95 %% %.4g … %.4g, scatter %.2f°' % (c['surface_energy_mj_m2'],
      *c['interval_68_mj_m2'], *c['interval_95_mj_m2'], c['simulation_scatter_deg']))"
# The same calibration over a sweep (kind = "repose", 6 surface energies x 4 seeds, run here two
# at a time; resumable: run the script again).
[ -f sweep/sweep.json ] || "$ls" sweep plan "$here/fixtures/studies/repose_calibration.toml" -o sweep
"$ls" sweep run sweep --jobs 2 --threads 1
"$ls" sweep collect sweep -o sweep-results --force
[ -f sweep_calibration.json ] || "$ls" dem calibrate-repose --sweep sweep --target-deg 35.6 \
  --sigma-deg 1 -o sweep_calibration.json
/usr/bin/python3 - <<'PY'
import csv, json, numpy as np
rows = [r for r in csv.DictReader(l for l in open("sweep-results/repose.csv") if not l.startswith("#"))]
by = {}
for r in rows:
    by.setdefault(float(r["material.surface_energy_mj_m2"]), []).append(float(r["angle_deg"]))
for g in sorted(by):
    a = np.array(by[g])
    print("γ = %g mJ/m²: mean %.2f°, sd %.2f° over %d seeds (%s)" % (g, a.mean(), a.std(ddof=1), len(a), ", ".join("%.1f" % v for v in a)))
c = json.load(open("sweep_calibration.json"))
print("calibrated over the sweep: %.4g mJ/m², 68 %% %.4g … %.4g, 95 %% %.4g … %.4g, scatter %.2f°, curve σ %.2f°" % (
    c["surface_energy_mj_m2"], *c["interval_68_mj_m2"], *c["interval_95_mj_m2"], c["simulation_scatter_deg"], c["curve_sigma_deg"]))
PY
