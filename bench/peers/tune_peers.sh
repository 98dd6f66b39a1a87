#!/bin/bash
# Each peer at its own best neighbour-list settings: LIGGGHTS, LAMMPS and LAMMPS with the DMT
# cohesion overlay (the decks of run_peers.sh) at skins of 2, 3 and 5 µm (neigh_modify delay 0
# every EVERY check yes), in alternating rounds on one core with ours (bench_dem_seed, full
# cohesive model, the decks' roller position) on the same settled heap and time step. Prints every
# run's particle-steps/s, each peer's mean per skin, its best skin, and our ratio to that best.
#   usage: bash bench/peers/tune_peers.sh BUILD_DIR [ROUNDS (3)] [STEPS (500)]
#   SKINS="2e-6 3e-6 5e-6", EVERY=1, CPU=k (default 0), BENCH_DIR as for run_peers.sh.
set -euo pipefail
build=$(realpath "${1:?usage: tune_peers.sh BUILD_DIR [ROUNDS] [STEPS]}")
rounds=${2:-3}
steps=${3:-500}
cpu=${CPU:-0}
skins=${SKINS:-2e-6 3e-6 5e-6}
every=${EVERY:-1}
here=$(dirname "$(realpath "$0")")
dir=${BENCH_DIR:-/tmp/layerscope-dem-bench}
for t in lmp liggghts; do
  command -v "$t" > /dev/null || { echo "tune_peers.sh: $t not found (apt-get install -y lammps liggghts)" >&2; exit 1; }
done
mkdir -p "$dir"
cd "$dir"
# shellcheck source=peer_inputs.sh
source "$here/peer_inputs.sh"
peer_inputs "$build" "$here"
loop_rate() {  # particle-steps/s of the timed run of a log (nan when it failed)
  [ -f "$1" ] || { echo nan; return; }
  awk -v want="$steps" '/^Loop time of/ { t = $4; s = $9; n = $12 }
    END { if (t > 0 && s == want) printf "%.4g", n * s / t; else print "nan" }' "$1"
}
pin() { OMP_NUM_THREADS=1 taskset -c "$cpu" "$@"; }
results=$dir/tune_peers.txt
: > "$results"
for r in $(seq "$rounds"); do
  if THREADS=1 ROLLER_X0_MM=-3.7 pin "$build/bench/bench_dem_seed" 40000 "$steps" > ours.log 2>&1; then
    echo "$r ours - $(grep -o '[0-9.e+]* particle-steps/s (' ours.log | head -1 | cut -d' ' -f1)" >> "$results"
  fi
  for skin in $skins; do
    rm -f lig_run.log lmp_run.log lmpd_run.log
    pin liggghts -in "$here/liggghts_seed.in" -var steps "$steps" -var skin "$skin" -var every "$every" \
      -log lig_run.log > /dev/null 2>&1 || true
    pin lmp -in "$here/lammps_seed.in" -var data heap.data -var steps "$steps" -var skin "$skin" \
      -var every "$every" -log lmp_run.log > /dev/null 2>&1 || true
    pin lmp -in "$here/lammps_seed_dmt.in" -var data heap.data -var steps "$steps" -var skin "$skin" \
      -var every "$every" -log lmpd_run.log > /dev/null 2>&1 || true
    echo "$r LIGGGHTS $skin $(loop_rate lig_run.log)" >> "$results"
    echo "$r LAMMPS $skin $(loop_rate lmp_run.log)" >> "$results"
    echo "$r LAMMPS-dmt $skin $(loop_rate lmpd_run.log)" >> "$results"
  done
  grep "^$r " "$results"
done
awk '$4 ~ /^[0-9.e+]+$/ { k = $2 " " $3; s[k] += $4; n[k]++ }
  END {
    for (k in s) m[k] = s[k] / n[k]
    ours = m["ours -"]
    printf "ours (full cohesion): %.3g particle-steps/s\n", ours
    split("LIGGGHTS LAMMPS LAMMPS-dmt", peers, " ")
    for (p = 1; p <= 3; ++p) {
      best = 0; bk = ""
      for (k in m) { split(k, a, " "); if (a[1] == peers[p]) { printf "  %-10s skin %s m: %.3g\n", a[1], a[2], m[k]; if (m[k] > best) { best = m[k]; bk = a[2] } } }
      printf "%-10s best: skin %s m, %.3g particle-steps/s; ours / best = %.2f\n", peers[p], bk, best, (best > 0 ? ours / best : 0)
    }
  }' "$results"
