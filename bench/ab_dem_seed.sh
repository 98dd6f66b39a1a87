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
# Per build and thread count: the mean, the median and the best leg (slow spells of a shared
# machine pull single legs down by up to 20 %; the median and the best are the robust figures).
for t in 1 2; do
  for side in a b; do
    awk -v s="$side" -v t="$t" '$3 == s && $4 == t { print $5 }' "$out/legs" | sort -g > "$out/$side$t"
  done
  [ -s "$out/a$t" ] && [ -s "$out/b$t" ] || continue
  paste -sd' ' "$out/a$t" "$out/b$t" | awk -v t="$t" -v na="$(wc -l < "$out/a$t")" '
    function med(lo, n) { return n % 2 ? v[lo + (n + 1) / 2] : (v[lo + n / 2] + v[lo + n / 2 + 1]) / 2 }
    NR == 1 { for (i = 1; i <= NF; i++) v[i] = $i; n1 = NF }
    NR == 2 { for (i = 1; i <= NF; i++) v[n1 + i] = $i; n2 = NF }
    END {
      for (i = 1; i <= n1; i++) sa += v[i]; for (i = 1; i <= n2; i++) sb += v[n1 + i]
      ma = med(0, n1); mb = med(n1, n2); ba = v[n1]; bb = v[n1 + n2]
      printf "%d thread(s): mean A %.4g B %.4g (B/A %.4f); median A %.4g B %.4g (B/A %.4f); best A %.4g B %.4g (B/A %.4f)\n",
             t, sa / n1, sb / n2, (sb / n2) / (sa / n1), ma, mb, mb / ma, ba, bb, bb / ba }'
done
