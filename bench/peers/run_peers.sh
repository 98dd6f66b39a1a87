#!/bin/bash
# The seed case on one core, in alternating rounds, on the same settled heap and time step:
# layerscope (bench_dem_seed with the decks' roller position ROLLER_X0_MM=-3.7: with the full
# cohesive model, and without cohesion, NO_ADHESION=1), LIGGGHTS (no cohesion), LAMMPS (no
# cohesion) and LAMMPS with the pull-off cohesion as an overlaid DMT sub-style. Prints each one's
# particle-steps/s per round (the timed run after each deck's 50-step warm-up) and our ratios.
#   usage: bash bench/peers/run_peers.sh BUILD_DIR [ROUNDS (3)] [STEPS (500)]
#   CPU=k pins every run to core k (default 0); BENCH_DIR as for bench_dem_seed.
# Needs Debian's lammps and liggghts (apt-get install -y lammps liggghts) and /usr/bin/python3.
set -euo pipefail
build=$(realpath "${1:?usage: run_peers.sh BUILD_DIR [ROUNDS] [STEPS]}")
rounds=${2:-3}
steps=${3:-500}
cpu=${CPU:-0}
here=$(dirname "$(realpath "$0")")
dir=${BENCH_DIR:-/tmp/layerscope-dem-bench}
for t in lmp liggghts; do
  command -v "$t" > /dev/null || {
    echo "run_peers.sh: $t not found (apt-get install -y lammps liggghts)" >&2
    exit 1
  }
done
[ -x "$build/bench/bench_dem_seed" ] || {
  echo "run_peers.sh: $build/bench/bench_dem_seed not built" >&2
  exit 1
}
mkdir -p "$dir"
cd "$dir"
# shellcheck source=peer_inputs.sh
source "$here/peer_inputs.sh"
peer_inputs "$build" "$here"

# particle-steps/s of the timed run: the last "Loop time of T on 1 procs for S steps with N atoms"
# of a log, if it is the run of $steps steps (else the run failed: nan).
loop_rate() {
  [ -f "$1" ] || {
    echo nan
    return
  }
  awk -v want="$steps" '/^Loop time of/ { t = $4; s = $9; n = $12 }
    END { if (t > 0 && s == want) printf "%.3g", n * s / t; else print "nan" }' "$1"
}
# Ours (one thread), with the peers' roller position: the same case; nan if it failed.
ours_rate() {
  if THREADS=1 ROLLER_X0_MM=-3.7 OMP_NUM_THREADS=1 taskset -c "$cpu" env "$@" \
    "$build/bench/bench_dem_seed" 40000 "$steps" > ours.log 2>&1; then
    grep -o '[0-9.e+]* particle-steps/s (' ours.log | head -1 | cut -d' ' -f1 || echo nan
  else
    echo nan
  fi
}
pin() { OMP_NUM_THREADS=1 taskset -c "$cpu" "$@"; }

printf "%-6s %-14s %-14s %-12s %-12s %-12s\n" round layerscope layerscope-nc LIGGGHTS LAMMPS \
  LAMMPS-dmt
all=""
for r in $(seq "$rounds"); do
  rm -f ours.log lig_run.log lmp_run.log lmpd_run.log
  ours=$(ours_rate)
  nc=$(ours_rate NO_ADHESION=1)
  pin liggghts -in "$here/liggghts_seed.in" -var steps "$steps" -log lig_run.log > /dev/null 2>&1 || true
  pin lmp -in "$here/lammps_seed.in" -var data heap.data -var steps "$steps" -log lmp_run.log \
    > /dev/null 2>&1 || true
  pin lmp -in "$here/lammps_seed_dmt.in" -var data heap.data -var steps "$steps" \
    -log lmpd_run.log > /dev/null 2>&1 || true
  lig=$(loop_rate lig_run.log) lmp=$(loop_rate lmp_run.log) dmt=$(loop_rate lmpd_run.log)
  printf "%-6s %-14s %-14s %-12s %-12s %-12s\n" "$r" "$ours" "$nc" "$lig" "$lmp" "$dmt"
  all="$all $ours $nc $lig $lmp $dmt"
done
# Means over the rounds that gave a number (particle-steps/s per core), and the ratios: ours with
# cohesion against LIGGGHTS (no cohesion) and LAMMPS with cohesion; ours without against LAMMPS
# without.
echo "$all" | awk '{
  for (i = 1; i <= NF; ++i) { c = (i - 1) % 5; if ($i ~ /^[0-9.e+]+$/) { sum[c] += $i; cnt[c]++ } }
  for (c = 0; c < 5; ++c) m[c] = cnt[c] > 0 ? sum[c] / cnt[c] : 0
  printf "means: layerscope %.3g (without cohesion %.3g), LIGGGHTS %.3g, LAMMPS %.3g, LAMMPS-dmt %.3g\n",
    m[0], m[1], m[2], m[3], m[4]
  if (m[2] > 0 && m[4] > 0 && m[3] > 0)
    printf "ratios: %.2f x LIGGGHTS, %.2f x LAMMPS with cohesion; without cohesion %.2f x LAMMPS\n",
      m[0] / m[2], m[0] / m[4], m[1] / m[3] }'
