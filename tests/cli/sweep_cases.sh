#!/usr/bin/env bash
# `layerscope sweep` cases, one per CTest test: bash sweep_cases.sh CASE (environment: lib.sh).
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"
tiny=$HELPERS/tiny_sweep.toml

# repose_manifest FILE GAMMAS SEEDS: an angle-of-repose sweep of the small box test
# (tests/dem/repose_box.toml) over surface energies x seeds.
repose_manifest() {
  printf 'kind = "repose"\nbase_config = "%s"\n[axes]\n"material.surface_energy_mj_m2" = [%s]\nseed = [%s]\n' \
    "$HELPERS/../dem/repose_box.toml" "$2" "$3" > "$1"
}

# same_angles A B: every member's angle of repose in two sweep directories is bit-identical.
same_angles() {
  "$PY" - "$1" "$2" <<'PY' || fail "angles differ: $1 $2"
import glob, h5py, os, sys
a = sorted(glob.glob(sys.argv[1] + "/members/*/repose.h5"))
b = sorted(glob.glob(sys.argv[2] + "/members/*/repose.h5"))
assert [os.path.basename(os.path.dirname(p)) for p in a] == [os.path.basename(os.path.dirname(p)) for p in b] and a, (a, b)
for p, q in zip(a, b):
    x, y = h5py.File(p)["repose"].attrs["angle_deg"], h5py.File(q)["repose"].attrs["angle_deg"]
    assert x == y, (p, x, y)
PY
}

# same_layers A B: every member's depth in two collected results is bit-identical.
same_layers() {
  "$PY" - "$1" "$2" <<'PY' || fail "collected layers differ: $1 $2"
import h5py, numpy as np, sys
a, b = h5py.File(sys.argv[1] + "/layers.h5"), h5py.File(sys.argv[2] + "/layers.h5")
assert sorted(a["layers"]) == sorted(b["layers"]) and len(a["layers"]) == 4, (list(a["layers"]), list(b["layers"]))
for k in a["layers"]:
    assert np.array_equal(a["layers"][k]["depth"][()], b["layers"][k]["depth"][()]), k
PY
}

case $case_name in
sweep_plan)
  expect_rc 0 "${ls_[@]}" sweep plan "$FIXTURES/studies/quick_sweep.toml" -o quick
  out_has "4 members, 1 heap group(s)"; out_has "core-hours"; out_has "MiB"
  for id in m000-g0.02-rpm0 m001-g0.02-rpm500 m002-g2.56-rpm0 m003-g2.56-rpm500; do
    [ -f "quick/members/$id/config.toml" ] || fail "no member $id"
  done
  expect_rc 0 "${ls_[@]}" sweep plan "$FIXTURES/studies/seed_sweep.toml" -o seed
  out_has "48 members, 2 heap group(s)"
  "$PY" - <<'PY' || fail "seed sweep members"
import json, tomllib
s = json.load(open("seed/sweep.json"))
assert len(s["members"]) == 48 and len(s["heap_groups"]) == 2
ids = [m["id"] for m in s["members"]]
assert len(set(ids)) == 48
# Case 3 (500 rpm, 5 mm/s) x Al-10Si-Mg x 0.64 mJ/m^2: member 32 + 8 + 5.
m = s["members"][45]
assert m["id"] == "m045-alsimg-g0.64-rpm500-v5", m["id"]
c = tomllib.load(open("seed/members/" + m["id"] + "/config.toml", "rb"))
assert c["material"]["name"] == "Al-10Si-Mg" and c["material"]["density_kg_m3"] == 2670
assert c["material"]["surface_energy_mj_m2"] == 0.64
assert c["spreader"]["rpm"] == 500 and c["spreader"]["traverse_mm_s"] == 5
assert c["particles"]["count"] == 42000
# The two pseudo-materials settle two heaps; every member of a group shares its material.
for g in s["heap_groups"]:
    names = {tomllib.load(open("seed/members/" + ids[k] + "/config.toml", "rb"))["material"]["name"] for k in g["members"]}
    assert len(names) == 1 and len(g["members"]) == 24, (names, len(g["members"]))
PY
  # The same manifest again: left as it is; another manifest into it: refused.
  expect_rc 0 "${ls_[@]}" sweep plan "$FIXTURES/studies/quick_sweep.toml" -o quick
  out_has "already planned"
  expect_rc 6 "${ls_[@]}" sweep plan "$tiny" -o quick
  err_has "holds another sweep" ;;
sweep_bad_input)
  printf 'base_preset = "quick"\naxis = 1\n[axes]\n"seed" = [1, 2]\n' > unknown.toml
  expect_rc 4 "${ls_[@]}" sweep plan unknown.toml -o d1
  err_has "unknown key 'axis' (line 2)"; no_file d1
  printf 'base_preset = "quick"\n[axes]\n"spreader.rmp" = [0, 500]\n' > nokey.toml
  expect_rc 4 "${ls_[@]}" sweep plan nokey.toml -o d2
  err_has "axis 'spreader.rmp' (line 3)"; err_has "unknown key 'spreader.rmp'"; no_file d2
  printf 'base_preset = "quick"\n[axes]\n"spreader.rpm" = []\n' > empty.toml
  expect_rc 4 "${ls_[@]}" sweep plan empty.toml -o d3
  err_has "axis 'spreader.rpm' (line 3) is empty"; no_file d3
  printf 'base_preset = "quick"\n[axes]\n"spreader.rpm" = [0, 500, 0]\n' > twice.toml
  expect_rc 4 "${ls_[@]}" sweep plan twice.toml -o d4
  err_has "same point"; no_file d4
  printf 'base_preset = "quick"\n[axes]\n"spreader.rpm" = [0]\n[[cases]]\n"spreader.rpm" = 5\n' > both.toml
  expect_rc 4 "${ls_[@]}" sweep plan both.toml -o d5
  err_has "is also an axis"; no_file d5
  printf 'base_preset = "quick"\n[axes]\n"spreader.rpm" = [-5]\n' > range.toml
  expect_rc 4 "${ls_[@]}" sweep plan range.toml -o d6
  err_has "spreader.rpm"; no_file d6
  mkdir other && touch other/x
  expect_rc 6 "${ls_[@]}" sweep plan "$tiny" -o other
  err_has "not a sweep directory"
  expect_rc 3 "${ls_[@]}" sweep status other
  err_has "no sweep.json"
  only_entries 7 ;;
sweep_local_jobs)
  # --jobs 1 and --jobs 2 give bit-identical layers; the table's metrics match numpy.
  expect_rc 0 "${ls_[@]}" sweep plan "$tiny" -o a
  expect_rc 0 "${ls_[@]}" sweep plan "$tiny" -o b
  expect_rc 5 "${ls_[@]}" sweep status a
  out_has "not started"; err_has "4 of 4 members are not done"
  expect_rc 0 "${ls_[@]}" sweep run a --jobs 1 --threads 2
  out_has "[4/4]"; out_has "ETA"
  expect_rc 0 "${ls_[@]}" sweep run b --jobs 2 --threads 1
  expect_rc 0 "${ls_[@]}" sweep status b
  out_has "4 of 4 members done"
  expect_rc 0 "${ls_[@]}" sweep run a
  out_has "0 of 4 members to run"
  expect_rc 0 "${ls_[@]}" sweep collect a -o ra
  expect_rc 0 "${ls_[@]}" sweep collect b -o rb
  same_layers ra rb
  "$PY" - <<'PY' || fail "collected table"
import csv, h5py, numpy as np, tomllib
rows = list(csv.DictReader(l for l in open("ra/sweep.csv") if not l.startswith("#")))
f = h5py.File("ra/layers.h5")
assert [r["member"] for r in rows] == sorted(f["layers"]), [r["member"] for r in rows]
for r in rows:
    g = f["layers"][r["member"]]
    d = g["depth"][()].astype(np.float64)
    assert abs(float(r["mean_um"]) - d.mean()) < 1e-9 * max(1, d.mean()), (r["mean_um"], d.mean())
    assert abs(float(r["variance_um2"]) - d.var()) < 1e-9 * max(1, d.var())
    assert float(r["material.surface_energy_mj_m2"]) == g.attrs["sweep_material.surface_energy_mj_m2"]
    assert float(r["spreader.rpm"]) == g.attrs["sweep_spreader.rpm"]
m = tomllib.load(open("ra/study.toml", "rb"))
assert m["sweep"]["parameter"] == "surface_energy_mj_m2"
assert {l["group"] for l in m["layers"]} == {"rpm 0", "rpm 500"}
PY
  expect_rc 0 "${ls_[@]}" report ra/study.toml -o report
  [ -f report/sweep_mean_um.csv ] || fail "no sweep figure" ;;
sweep_kill_resume)
  # A sweep killed with SIGKILL in its second member and run again: the finished member is not
  # redone, and every layer is bit-identical to an uninterrupted sweep.
  printf 'base_config = "%s"\n[axes]\n"material.surface_energy_mj_m2" = [0.02, 2.56]\n"spreader.rpm" = [0, 500]\n[[cases]]\n"output.checkpoint_minutes" = 0.0002\n' \
    "$HELPERS/../dem/tiny_spread.toml" > ckpt.toml
  expect_rc 0 "${ls_[@]}" sweep plan ckpt.toml -o k
  expect_rc 0 "${ls_[@]}" sweep plan ckpt.toml -o u
  expect_rc 0 "${ls_[@]}" sweep run u --threads 2
  setsid "${ls_[@]}" sweep run k --threads 2 > run.out 2>&1 &
  pid=$!
  for _ in $(seq 1 3000); do  # (up to 150 s: member 0 settles the heap first, on a busy machine)
    ls k/members/m001-*/layer.h5.checkpoint.h5 >/dev/null 2>&1 && break
    sleep 0.05
  done
  ls k/members/m001-*/layer.h5.checkpoint.h5 >/dev/null 2>&1 || fail "no checkpoint of member 1 appeared"
  kill -KILL -- -"$pid"; wait "$pid" 2>/dev/null
  m0=$(echo k/members/m000-*/layer.h5)
  [ -f "$m0" ] || fail "member 0 was not done before the kill"
  before=$(stat -c %Y.%s "$m0")
  expect_rc 5 "${ls_[@]}" sweep status k
  out_has "is gone (killed?)"
  expect_rc 0 "${ls_[@]}" sweep run k --threads 2
  out_has "3 of 4 members to run"
  [ "$(stat -c %Y.%s "$m0")" = "$before" ] || fail "member 0 was redone"
  expect_rc 0 "${ls_[@]}" sweep collect k -o rk
  expect_rc 0 "${ls_[@]}" sweep collect u -o ru
  same_layers rk ru ;;
sweep_parallel)
  command -v parallel >/dev/null || { echo "GNU parallel not installed: skipped"; exit 77; }
  expect_rc 0 "${ls_[@]}" sweep plan "$tiny" -o p
  expect_rc 0 "${ls_[@]}" sweep plan "$tiny" -o s
  expect_rc 0 "${ls_[@]}" sweep parallel p --jobs 2
  out_has "parallel --jobs 2"
  cmd=$(cat "$work/out")
  bash -c "$cmd" > par.out 2>&1 || { cat par.out >&2; fail "the printed GNU parallel command failed"; }
  expect_rc 0 "${ls_[@]}" sweep status p
  expect_rc 0 "${ls_[@]}" sweep run s --jobs 1 --threads 1
  expect_rc 0 "${ls_[@]}" sweep collect p -o rp
  expect_rc 0 "${ls_[@]}" sweep collect s -o rs
  same_layers rp rs
  # Angle-of-repose members under GNU parallel equal the local engine's.
  repose_manifest repose.toml "0.02, 0.08" "1"
  expect_rc 0 "${ls_[@]}" sweep plan repose.toml -o rpp
  expect_rc 0 "${ls_[@]}" sweep plan repose.toml -o rpl
  expect_rc 0 "${ls_[@]}" sweep parallel rpp --jobs 2
  cmd=$(cat "$work/out")
  bash -c "$cmd" > rpar.out 2>&1 || { cat rpar.out >&2; fail "the GNU parallel command of the repose sweep failed"; }
  expect_rc 0 "${ls_[@]}" sweep run rpl --jobs 2 --threads 1
  same_angles rpp rpl ;;
sweep_repose)
  # An angle-of-repose sweep (5 surface energies x 3 seeds) on the local engine; a member equals
  # `dem repose` of its configuration bit for bit; the table holds every member's stored angle;
  # calibrate-repose --sweep recovers γ = 0.02 mJ/m² of a synthetic target made by the tool at
  # seeds the sweep did not use (7-9; σ: the target's standard error) within its 95 % interval.
  repose_manifest grid.toml "0.01, 0.014, 0.02, 0.028, 0.04" "1, 2, 3"
  expect_rc 0 "${ls_[@]}" sweep plan grid.toml -o g
  out_has "15 angle-of-repose members, 15 heap group(s)"
  expect_rc 0 "${ls_[@]}" sweep run g --jobs 2 --threads 1
  out_has "[15/15]"
  expect_rc 0 "${ls_[@]}" sweep status g
  out_has "angle of repose"; out_has "15 of 15 members done"
  expect_rc 0 "${ls_[@]}" dem repose -c g/members/m007-g0.02-s2/config.toml -o solo.h5
  expect_rc 0 "${ls_[@]}" sweep collect g -o rg
  out_has "repose.csv"
  for s in 7 8 9; do
    expect_rc 0 "${ls_[@]}" dem repose -c "$HELPERS/../dem/repose_box.toml" --surface-energy-mj-m2 0.02 --seed $s -o t$s.h5
  done
  read -r theta sigma < <("$PY" -c "
import h5py, numpy as np
a = [h5py.File('t%d.h5' % s)['repose'].attrs['angle_deg'] for s in (7, 8, 9)]
print(np.mean(a), np.std(a, ddof=1) / np.sqrt(3))")
  expect_rc 0 "${ls_[@]}" dem calibrate-repose --sweep g --target-deg "$theta" --sigma-deg "$sigma" -o cal.json
  out_has "15 tests"
  "$PY" - "$theta" "$sigma" <<'PY' || fail "repose sweep"
import csv, h5py, json, numpy as np, sys
solo = h5py.File("solo.h5")["repose"].attrs["angle_deg"]
member = h5py.File("g/members/m007-g0.02-s2/repose.h5")["repose"].attrs["angle_deg"]
assert solo == member, (solo, member)
rows = list(csv.DictReader(l for l in open("rg/repose.csv") if not l.startswith("#")))
assert len(rows) == 15
for r in rows:
    a = h5py.File("g/members/%s/repose.h5" % r["member"])["repose"].attrs["angle_deg"]
    assert abs(float(r["angle_deg"]) - a) < 1e-12 * a, (r, a)
    assert r["seed"] == r["member"][-1], r
# The curve: the mean over seeds per γ (numpy); the scatter pooled over γ.
ang = {}
for r in rows:
    ang.setdefault(float(r["material.surface_energy_mj_m2"]), []).append(float(r["angle_deg"]))
c = json.load(open("cal.json"))
g = sorted(ang)
assert np.allclose([p["angle_deg"] for p in c["curve"]], [np.mean(ang[k]) for k in g], atol=1e-12)
pooled = np.sqrt(sum(np.var(ang[k]) * len(ang[k]) for k in g) / sum(len(ang[k]) - 1 for k in g))
assert abs(c["simulation_scatter_deg"] - pooled) < 1e-9, (c["simulation_scatter_deg"], pooled)
assert abs(c["curve_sigma_deg"] - pooled / np.sqrt(3)) < 1e-9
lo, hi = c["interval_95_mj_m2"]
print("angles at 0.01 ... 0.04 mJ/m²: %s°; target %.2f ± %.2f°: γ = %.4g mJ/m², 95 %% %.4g … %.4g, scatter %.2f°" % (
    ", ".join("%.2f" % np.mean(ang[k]) for k in g), float(sys.argv[1]), float(sys.argv[2]),
    c["surface_energy_mj_m2"], lo, hi, pooled))
assert lo <= 0.02 <= hi, (lo, hi)
assert c["interval_68_mj_m2"][0] >= lo and c["interval_68_mj_m2"][1] <= hi
PY
  # A sweep of spreading runs is refused; -c and --sweep together too.
  expect_rc 0 "${ls_[@]}" sweep plan "$tiny" -o spread
  expect_rc 4 "${ls_[@]}" dem calibrate-repose --sweep spread --target-deg 14 -o x.json
  err_has "not an angle-of-repose sweep"; no_file x.json
  expect_rc 4 "${ls_[@]}" dem calibrate-repose --sweep g -c "$HELPERS/../dem/repose_box.toml" --target-deg 14 -o x.json
  err_has "either -c/--config or --sweep"; no_file x.json
  printf 'kind = "pour"\nbase_preset = "quick"\n[axes]\nseed = [1, 2]\n' > kind.toml
  expect_rc 4 "${ls_[@]}" sweep plan kind.toml -o k
  err_has "'kind' (line 1)"; no_file k ;;
sweep_slurm_scripts)
  expect_rc 0 "${ls_[@]}" sweep plan "$tiny" -o q
  expect_rc 0 "${ls_[@]}" sweep slurm q --partition debug --time 0:30:00 --cpus-per-task 2 --mem 1G
  for f in settle.sbatch members.sbatch submit.sh; do bash -n "q/slurm/$f" || fail "$f: syntax"; done
  grep -qx '#SBATCH --array=0-3' q/slurm/members.sbatch || fail "members array"
  grep -qx '#SBATCH --array=0-0' q/slurm/settle.sbatch || fail "settle array"
  grep -qx '#SBATCH --requeue' q/slurm/members.sbatch || fail "requeue"
  grep -qx '#SBATCH --signal=B:TERM@120' q/slurm/members.sbatch || fail "signal"
  grep -qx '#SBATCH --partition=debug' q/slurm/members.sbatch || fail "partition"
  grep -q -- '--dependency=afterok:' q/slurm/submit.sh || fail "dependency"
  grep -q -- '--member "$SLURM_ARRAY_TASK_ID"' q/slurm/members.sbatch || fail "member index" ;;
sweep_slurm_cluster)
  # A one-node Slurm cluster (munged, slurmctld, slurmd) in the work directory runs the tiny sweep
  # from the generated submit.sh; one member is sent TERM mid-run, checkpoints, is requeued and
  # resumes. Every layer is bit-identical to a local run.
  for c in munged slurmctld slurmd sbatch squeue scancel scontrol sinfo; do
    command -v "$c" >/dev/null || { echo "Slurm/munge not installed ($c missing): skipped"; exit 77; }
  done
  # shellcheck source=slurm_cluster.sh
  source "$HELPERS/slurm_cluster.sh"
  start_slurm_cluster "$work/cluster" || fail "the Slurm cluster did not start"
  printf 'base_config = "%s"\n[axes]\n"material.surface_energy_mj_m2" = [0.02, 2.56]\n"spreader.rpm" = [0, 500]\n[[cases]]\n"output.checkpoint_minutes" = 0.0002\n' \
    "$HELPERS/../dem/tiny_spread.toml" > ckpt.toml
  expect_rc 0 "${ls_[@]}" sweep plan ckpt.toml -o c
  expect_rc 0 "${ls_[@]}" sweep plan ckpt.toml -o l
  expect_rc 0 "${ls_[@]}" sweep slurm c --cpus-per-task 2 --mem 500M --time 0:10:00
  submitted=$(bash c/slurm/submit.sh) || fail "submit.sh failed"
  mj=$(echo "$submitted" | sed -E 's/.*members job ([0-9]+).*/\1/')
  for _ in $(seq 1 3000); do  # (up to 150 s, as above)
    ls c/members/m001-*/layer.h5.checkpoint.h5 >/dev/null 2>&1 && break
    sleep 0.05
  done
  ls c/members/m001-*/layer.h5.checkpoint.h5 >/dev/null 2>&1 || fail "member 1 made no checkpoint"
  scancel --batch --signal=TERM "${mj}_1" || true
  # Wait for the array (a requeued task waits for its begin time: made now).
  for _ in $(seq 1 300); do
    [ -z "$(squeue -h -j "$mj" 2>/dev/null)" ] && break
    scontrol update JobId="${mj}_1" StartTime=now >/dev/null 2>&1 || true
    sleep 1
  done
  [ -z "$(squeue -h -j "$mj" 2>/dev/null)" ] || { squeue >&2; fail "the members did not finish"; }
  log=$(echo c/slurm/logs/members_"${mj}"_1.out)
  # (The requeued run's log replaces the first: it resumes from the checkpoint TERM made.)
  grep -q "resuming .*m001-.*checkpoint.h5" "$log" || { cat "$log" >&2; fail "member 1 was not stopped by TERM and resumed"; }
  expect_rc 0 "${ls_[@]}" sweep status c
  expect_rc 0 "${ls_[@]}" sweep run l --threads 2
  expect_rc 0 "${ls_[@]}" sweep collect c -o rc
  expect_rc 0 "${ls_[@]}" sweep collect l -o rl
  same_layers rc rl
  # Angle-of-repose members as Slurm array tasks equal the local engine's.
  repose_manifest repose.toml "0.02, 0.08" "1"
  expect_rc 0 "${ls_[@]}" sweep plan repose.toml -o rsl
  expect_rc 0 "${ls_[@]}" sweep plan repose.toml -o rlo
  expect_rc 0 "${ls_[@]}" sweep slurm rsl --cpus-per-task 1 --mem 500M --time 0:10:00
  submitted=$(bash rsl/slurm/submit.sh) || fail "submit.sh of the repose sweep failed"
  rj=$(echo "$submitted" | sed -E 's/.*members job ([0-9]+).*/\1/')
  for _ in $(seq 1 300); do
    [ -z "$(squeue -h -j "$rj" 2>/dev/null)" ] && break
    sleep 1
  done
  [ -z "$(squeue -h -j "$rj" 2>/dev/null)" ] || { squeue >&2; fail "the repose members did not finish"; }
  expect_rc 0 "${ls_[@]}" sweep status rsl
  expect_rc 0 "${ls_[@]}" sweep run rlo --jobs 2 --threads 1
  same_angles rsl rlo ;;
*)
  fail "unknown case $case_name" ;;
esac
echo "ok: $case_name"
