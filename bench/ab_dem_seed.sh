#!/usr/bin/env bash
# Same-machine A/B of the DEM engine: runs bench_dem_seed of two builds alternately (A, B, A, B
# ...) on the same cached heap and prints each leg's particle-steps/s, the per-build means and
# B/A, and checks that both print the same state hash.
# Usage: bench/ab_dem_seed.sh BUILD_A BUILD_B [rounds=3] [run_steps=1000]
# (BUILD_X/bench/bench_dem_seed must exist; THREADS=1 or 2 limits the legs, as bench_dem_seed.)
set -euo pipefail
a=${1:?usage: ab_dem_seed.sh BUILD_A BUILD_B [rounds] [run_steps]} b=${2:?build B}
rounds=${3:-3} steps=${4:-1000}
grep -m1 'model name' /proc/cpuinfo
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for r in $(seq 1 "$rounds"); do
  for side in a b; do
    dir=$a; [ "$side" = b ] && dir=$b
    "$dir/bench/bench_dem_seed" 40000 "$steps" > "$out/$side.$r" 2>&1
    grep -o 'state [0-9a-f]*' "$out/$side.$r" | sort -u > "$out/$side.$r.state"
    grep -oE '[0-9] thread\(s\): .* particle-steps/s \(' "$out/$side.$r" |
      sed -E "s/^([0-9]) thread\(s\): .* ([0-9.e+]+) particle-steps\/s \(/round $r $side \1 \2/"
  done
done | tee "$out/legs"
if ! cat "$out"/*.state | sort -u | awk 'END { exit NR != 1 }'; then
  echo "state hashes differ:"; cat "$out"/*.state | sort | uniq -c; exit 1
fi
echo "state: $(cat "$out"/a.1.state)"
awk '{ s[$3 " " $4] += $5; n[$3 " " $4]++ }
  END { for (t = 1; t <= 2; t++) if (n["a " t] && n["b " t]) {
          ma = s["a " t] / n["a " t]; mb = s["b " t] / n["b " t]
          printf "%d thread(s): A %.4g, B %.4g particle-steps/s, B/A %.4f\n", t, ma, mb, mb / ma } }' \
  "$out/legs"
