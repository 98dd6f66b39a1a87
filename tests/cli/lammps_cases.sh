#!/usr/bin/env bash
# LAMMPS both ways: the same-physics cross-check against Debian's lmp, the exported quick deck
# under mpirun, and malformed data files. One CTest test per case: bash lammps_cases.sh CASE
# (environment: lib.sh). Skipped (77) with a message when lmp (or mpirun) is not installed.
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

need_lmp() {
  command -v lmp >/dev/null || { echo "SKIP: Debian's lammps (lmp) is not installed"; exit 77; }
}

# cross_config FILE STATE [ROLLER_START_MM FACETS]: our LAMMPS-compatible options (linear_history
# growth, radius lever arms, tangential damping 0.5 γ_n, no tension cut-off, no rolling, no
# cohesion), a fixed 0.5 µs step, one step per batch (so --stop-after-steps is exact), the
# roller far behind the pack unless a start is given.
cross_config() {
  cat > "$1" <<TOML
preset = "quick"
[material]
density_kg_m3 = 4430
surface_energy_mj_m2 = 0
[contact]
restitution = 0.4
tension_cutoff = false
friction = 0.4
rolling_model = "none"
tangential_damping_ratio = 0.5
tangential_history = "always"
lever_arm = "radius"
[particles]
min_radius_um = 5
max_radius_um = 20
[run]
dt_us = 0.5
[spreader]
start_x_mm = ${3:--8}
facets = ${4:-125}
[output]
force_sample_us = 0.5
window_mm = 1
[initial]
file = "$2"
TOML
}

# ours CONFIG STEPS OUT.h5: our engine's state after STEPS steps (the checkpoint of a stop).
ours() {
  expect_rc 7 "${ls_[@]}" dem spread -c "$1" -o unused.h5 --stop-after-steps "$2" --checkpoint "$3" --force
}

# theirs CONFIG STEPS DUMP_EVERY DIR: the exported deck run by serial lmp.
theirs() {
  expect_rc 0 "${ls_[@]}" dem export-lammps -c "$1" -o "$4" --steps "$2" --dump-every "$3" --force
  (cd "$4" && lmp -in in.lammps -log log.lammps -screen none) || fail "lmp on $4"
}

# last_dump DUMP STEP OUT: the snapshot of STEP from a dump series.
last_dump() {
  "$PY" - "$1" "$2" "$3" <<'PY' || fail "no step $2 in $1"
import sys
lines = open(sys.argv[1]).read().split("\n")
starts = [i for i, l in enumerate(lines) if l.startswith("ITEM: TIMESTEP")]
want = [i for i in starts if int(lines[i + 1]) == int(sys.argv[2])][0]
after = [i for i in starts if i > want]
open(sys.argv[3], "w").write("\n".join(lines[want:after[0] if after else len(lines)]))
PY
}

case $case_name in
lammps_exact_cross_check)
  # Exact: 280 settling spheres in a 0.2 mm periodic box (pair, substrate, friction and
  # periodic-image contacts from the first step), the roller far away. First-step forces and
  # torques to 1e-9 of the largest, positions after 1000 steps to 1e-9 m.
  need_lmp
  "$PY" "$HELPERS/lammps_exact.py" make s.data >/dev/null || fail "make state"
  cross_config c.toml s.data
  ours c.toml 1 one.h5
  ours c.toml 1000 k1000.h5
  theirs c.toml 1 1 d1
  theirs c.toml 1000 1000 d1000
  grep -q "pair_coeff \* \* hooke" d1/in.lammps || fail "deck without the hooke model"
  grep -q "linear_history" d1/in.lammps || fail "deck without linear_history"
  last_dump d1/steps.dump 1 l1.dump
  last_dump d1000/steps.dump 1000 l1000.dump
  "$PY" "$HELPERS/lammps_exact.py" forces l1.dump one.h5 1e-9 || fail "first-step forces"
  "$PY" "$HELPERS/lammps_exact.py" positions l1000.dump k1000.h5 1e-9 || fail "positions at 1000 steps"
  "$PY" "$HELPERS/lammps_exact.py" forces l1000.dump k1000.h5 1e-9 || fail "forces at 1000 steps" ;;
lammps_narrow_cross_check)
  # A width of 48 µm, 1.2 × the largest diameter, where neighbours half a period apart touch
  # through two images. First-step forces against lmp on the same box; the motion over 1000 steps
  # against lmp on the state replicated three times across (where each pair meets through one
  # image): in the narrow box LAMMPS departs from its own replicated run at its first
  # reneighbouring, as its pair histories are looked up by partner id, which cannot tell two
  # images of one partner apart (docs/lammps.md).
  need_lmp
  export EXACT_WIDTH_M=48e-6
  "$PY" "$HELPERS/lammps_exact.py" make s.data >made.txt || fail "make state"
  cat made.txt; grep -q " [1-9][0-9]* pairs overlapping through two images" made.txt || fail "no two-image pair"
  "$PY" "$HELPERS/lammps_exact.py" replicate s.data r.data || fail "replicate"
  cross_config c.toml s.data
  cross_config r.toml r.data
  ours c.toml 1 one.h5
  ours c.toml 1000 k1000.h5
  theirs c.toml 1 1 d1
  theirs r.toml 1000 1000 r1000
  last_dump d1/steps.dump 1 l1.dump
  last_dump r1000/steps.dump 1000 r.dump
  "$PY" "$HELPERS/lammps_exact.py" forces l1.dump one.h5 1e-9 || fail "first-step forces"
  "$PY" "$HELPERS/lammps_exact.py" copies r.dump k1000.h5 1e-9 || fail "1000 steps against the replicated run" ;;
lammps_touching_roller)
  # The same pack pushed against the roller (2000 facets here; LAMMPS's cylinder is exact):
  # agreement at 1000 steps within 1e-7 m and 5 % of the largest force.
  need_lmp
  "$PY" "$HELPERS/lammps_exact.py" make s.data --roller >/dev/null || fail "make state"
  cross_config c.toml s.data -0.75 2000
  ours c.toml 1000 k1000.h5
  theirs c.toml 1000 1000 d1000
  last_dump d1000/steps.dump 1000 l1000.dump
  "$PY" "$HELPERS/lammps_exact.py" positions l1000.dump k1000.h5 1e-7 || fail "positions"
  "$PY" "$HELPERS/lammps_exact.py" forces l1000.dump k1000.h5 0.05 || fail "forces" ;;
lammps_quick_deck_mpirun)
  # The quick preset without cohesion (with our LAMMPS-compatible options), exported and run by
  # `mpirun -np 2 lmp`: its layer's mean depth is within 3 sd of our engine's over four heaps.
  need_lmp
  command -v mpirun >/dev/null || { echo "SKIP: mpirun (openmpi-bin) is not installed"; exit 77; }
  printf 'preset = "quick"\n[material]\nsurface_energy_mj_m2 = 0\n[contact]\ntangential_history = "always"\nlever_arm = "radius"\n[run]\nrest_max_time_ms = 10\n' > q.toml
  for s in 1 2 3 4; do
    expect_rc 0 "${ls_[@]}" dem spread -c q.toml --seed "$s" --heap "h$s.h5" -o "ours$s.h5"
  done
  expect_rc 0 "${ls_[@]}" dem export-lammps -c q.toml --heap h1.h5 -o deck
  out_has "Where LAMMPS's physics differs"; out_has "rolling: LAMMPS's sds"
  grep -q "^#  - the roller is LAMMPS's exact cylinder" deck/in.lammps || fail "difference block"
  NP=2 LAYERSCOPE=$LAYERSCOPE sh deck/run.sh >run.log 2>&1 || { cat run.log; fail "run.sh"; }
  [ -s deck/lammps_layer.h5 ] || fail "no layer read back"
  "$PY" - <<'PY' || fail "LAMMPS layer against ours"
import h5py, numpy as np
ours = [h5py.File(f"ours{s}.h5")["layers/dem_quick/depth"][()].mean() for s in (1, 2, 3, 4)]
lmp = h5py.File("deck/lammps_layer.h5")["layers/lammps/depth"][()]
m, sd = np.mean(ours), np.std(ours, ddof=1)
print("ours %s um (mean %.2f, sd %.2f); LAMMPS %.2f um, %.2f sd away" % (np.round(ours, 2), m, sd, lmp.mean(), abs(lmp.mean() - m) / sd))
assert lmp.shape == h5py.File("ours1.h5")["layers/dem_quick/depth"].shape
assert abs(lmp.mean() - m) <= 3 * sd, (lmp.mean(), m, sd)
PY
  ;;
lammps_bad_data)
  # Malformed data files: clear errors naming the file and line, nothing written.
  base='bad\n\n2 atoms\n1 atom types\n\n0 1e-3 xlo xhi\n0 2e-4 ylo yhi\n0 1e-3 zlo zhi\n\n'
  printf "${base}Atoms # full\n\n1 1 1 0 1e-4 1e-4 1e-4\n2 1 1 0 2e-4 1e-4 1e-4\n" > style.data
  expect_rc 3 "${ls_[@]}" dem spread --preset quick --initial style.data -o a.h5
  err_has "style.data:10: atom style 'full'"; no_file a.h5
  printf "${base}Velocities\n\n1 0 0 0 0 0 0\n" > noatoms.data
  expect_rc 3 "${ls_[@]}" dem spread --preset quick --initial noatoms.data -o a.h5
  err_has "noatoms.data"; no_file a.h5
  printf "${base}Atoms # sphere\n\n1 1 3e-5 4430 1e-4 1e-4 1e-4\n1 1 3e-5 4430 2e-4 1e-4 1e-4\n" > dup.data
  expect_rc 3 "${ls_[@]}" dem spread --preset quick --initial dup.data -o a.h5
  err_has "dup.data:13: atom id 1 appears twice"
  printf "${base}Atoms # sphere\n\n1 1 30 4430 1e-4 1e-4 1e-4\n2 1 30 4430 2e-4 1e-4 1e-4\n" > big.data
  expect_rc 3 "${ls_[@]}" dem spread --preset quick --initial big.data -o a.h5
  err_has "big.data:12: atom 1 has a diameter"; err_has "are the units (si) right?"
  printf "${base}Atoms # sphere\n\n1 1 3e-5 4.43 1e-4 1e-4 1e-4\n2 1 3e-5 4.43 2e-4 1e-4 1e-4\n" > rho.data
  expect_rc 4 "${ls_[@]}" dem spread --preset quick --initial rho.data -o a.h5
  err_has "density 4.43"; err_has "4430"
  only_entries 5
  # A settled heap made with another configuration is refused, as a run reusing it would be.
  printf 'preset = "quick"\n[particles]\ncount = 300\n[geometry]\nbed_length_mm = 1.2\nwidth_mm = 0.2\nheap_length_mm = 0.5\n' > h1.toml
  expect_rc 0 "${ls_[@]}" dem export-lammps -c h1.toml --heap h.h5 -o d1
  sed 's/count = 300/count = 320/' h1.toml > h2.toml
  expect_rc 4 "${ls_[@]}" dem export-lammps -c h2.toml --heap h.h5 -o d2
  err_has "h.h5: this settled heap was made with another configuration"; err_has "count = 320"
  no_file d2 ;;
*) fail "unknown case $case_name" ;;
esac
