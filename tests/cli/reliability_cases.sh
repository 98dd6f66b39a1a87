#!/usr/bin/env bash
# Reliability: sizes a file claims are checked before anything is allocated, grid keys have
# bounds, bad particles name their file and line, multi-file outputs are all or nothing, readers
# read every frame. One CTest test per case: bash reliability_cases.sh CASE (environment: lib.sh).
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

case $case_name in
sizes_checked_before_allocation)
  "$PY" "$HELPERS/evil_files.py" . || fail "evil files"
  for cmd in "metrics huge.tif" "psd huge.tif -o s.csv" "washboard --map huge.tif --traverse-mm-s 50 --rpm 250" \
             "metrics nostorage.h5:x"; do
    # shellcheck disable=SC2086
    expect_rc 3 "${ls_[@]}" $cmd --pixel-size-um 15.5
    err_has "more than the memory budget"
  done
  expect_rc 4 "${ls_[@]}" report huge.tif -o rep --pixel-size-um 15.5  # a study's layer: exit 4
  err_has "huge.tif: needs 37.3 GiB"; no_file rep
  expect_rc 3 "${ls_[@]}" metrics short.tif --pixel-size-um 15.5
  err_has "short.tif: strip 0"; err_has "beyond the end of the file"
  expect_rc 3 "${ls_[@]}" metrics nostorage.h5:y
  err_has "holds no data"
  expect_rc 3 "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth huge.tif -o sim
  err_has "huge.tif"; no_file sim
  expect_rc 3 "${ls_[@]}" xray gain --dark huge16.tif --flats huge16.tif huge16.tif
  err_has "huge16.tif: frame 0 (page 0)"; err_has "memory budget"
  mkdir st && "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_1" -o st \
    --baseline-frames 2 --sample-frames 2 --dark-frames 2 >/dev/null 2>&1 || fail "simulate"
  expect_rc 3 "${ls_[@]}" xray invert -c "$FIXTURES/xray/ti64.toml" --dark st/dark.tif --baseline st/baseline.tif \
    --sample huge16.tif -o inv.h5
  err_has "huge16.tif"; no_file inv.h5
  # The budget is an option: a 1.4 MiB map that fits by default is refused under 1 MiB.
  "$PY" -c "import numpy as np, tifffile; tifffile.imwrite('ok.tif', np.full((600, 600), 40, np.float32))" \
    || fail "ok.tif"
  expect_rc 0 "${ls_[@]}" metrics ok.tif --pixel-size-um 15.5
  expect_rc 3 "${ls_[@]}" --max-memory 1M metrics ok.tif --pixel-size-um 15.5
  err_has "(raise it with --max-memory)"
  expect_rc 4 "${ls_[@]}" --max-memory 12 metrics "$tif"
  err_has "--max-memory 12" ;;
grid_keys_bounded)
  for kv in "energy step_kev 1e-308" "source kv 1e9" "inversion depth_max_um 1e10" "inversion depth_step_um 1e-7"; do
    set -- $kv
    "$PY" - "$FIXTURES/xray/ti64.toml" "$1" "$2" "$3" <<'PY' || fail "edit config"
import re, sys
path, sec, key, v = sys.argv[1:]
t = open(path).read()
if re.search(r"^%s\s*=" % key, t, re.M):
    t = re.sub(r"^(%s\s*=).*$" % key, r"\g<1> " + v, t, count=1, flags=re.M)
elif re.search(r"^\[%s\]" % sec, t, re.M):
    t = re.sub(r"^(\[%s\])$" % sec, r"\1\n%s = %s" % (key, v), t, count=1, flags=re.M)
else:
    t += "\n[%s]\n%s = %s\n" % (sec, key, v)
open("bad.toml", "w").write(t)
PY
    SECONDS=0
    expect_rc 4 timeout 30 "${ls_[@]}" xray curve -c bad.toml -o c.csv
    err_has "'$1.$2'"; no_file c.csv
    [ "$SECONDS" -le 5 ] || fail "$1.$2 took $SECONDS s to refuse"
  done
  printf 'preset = "quick"\n[output]\npixel_um = 0.2\n[geometry]\nwidth_mm = 100\nbed_length_mm = 1000\n' > big.toml
  expect_rc 4 "${ls_[@]}" dem spread -c big.toml -o a.h5
  err_has "'output.pixel_um'"; no_file a.h5 ;;
bad_particle_named)
  "$PY" "$HELPERS/evil_files.py" . || fail "evil files"
  expect_rc 3 "${ls_[@]}" dem depth nan.dump -o d.h5
  err_has "nan.dump:13: expected a finite number for x, found 'nan'"; no_file d.h5
  # Found by fuzz_particles: a timestep beyond long long was converted before it was checked.
  printf 'ITEM: UNITS\nsi\nITEM: TIMESTEP\n4%066d\nITEM: NUMBER OF ATOMS\n1e300\n' 0 > huge_ts.dump
  expect_rc 3 "${ls_[@]}" dem depth huge_ts.dump -o d.h5
  err_has "huge_ts.dump:4: TIMESTEP"; err_has "expected a whole number"
  printf 'ITEM: UNITS\nsi\nITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1e300\n' > huge_n.dump
  expect_rc 3 "${ls_[@]}" dem depth huge_n.dump -o d.h5
  err_has "huge_n.dump:6: NUMBER OF ATOMS"; no_file d.h5 ;;
outputs_all_or_nothing)
  expect_rc 6 "${ls_[@]}" metrics "$set_" --set --csv -o set.csv --cdf missing_dir/band.csv
  no_file set.csv
  "$PY" "$HELPERS/evil_files.py" . || fail "evil files"
  printf 'ITEM: UNITS\nsi\nITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp ff\n0 1e-3\n0 1e-3\n0 1e-3\nITEM: ATOMS id x y z radius\n1 5e-4 5e-4 2e-5 1.5e-5\n' > one.dump
  expect_rc 6 "${ls_[@]}" dem depth one.dump -o out.h5 --tiff missing_dir/out.tif --window-mm 0.5
  no_file out.h5
  expect_rc 0 "${ls_[@]}" dem depth one.dump -o out.h5 --tiff out.tif --window-mm 0.5
  [ -s out.h5 ] && [ -s out.tif ] || fail "both outputs" ;;
gain_reads_every_frame)
  # A flat stack damaged after its first two frames is refused, naming the frame.
  for lv in 400 4000; do
    mkdir "l$lv"
    "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_1" -o "l$lv" --flat-level-dn $lv \
      --baseline-frames 4 --sample-frames 1 --dark-frames 2 --seed $lv >/dev/null 2>&1 || fail "simulate $lv"
  done
  expect_rc 0 "${ls_[@]}" xray gain --dark l400/dark.tif --flats l400/baseline.tif l4000/baseline.tif
  size=$(stat -c %s l4000/baseline.tif)
  truncate -s $((size * 3 / 4 + 1000)) l4000/baseline.tif
  expect_rc 3 "${ls_[@]}" xray gain --dark l400/dark.tif --flats l400/baseline.tif l4000/baseline.tif
  err_has "l4000/baseline.tif"; err_has "after page 2" ;;
spread_sigkill_resume)
  # dem spread killed with SIGKILL at 10 random moments (checkpoints every ~12 ms of wall time,
  # so some kills land inside a checkpoint write), resumed each time: the final layer, particles
  # and spreader-force history are bit-identical to an uninterrupted run.
  printf 'preset = "quick"\n[particles]\ncount = 1500\n[geometry]\nbed_length_mm = 2.0\nwidth_mm = 0.2\nheap_length_mm = 0.8\n[output]\nwindow_mm = 1.0\ncheckpoint_minutes = 0.0002\n' > k.toml
  expect_rc 0 "${ls_[@]}" dem spread -c k.toml -o ref.h5
  RANDOM=7
  kills=0
  while [ $kills -lt 10 ]; do
    args=(dem spread -c k.toml -o run.h5)
    [ -f run.h5.checkpoint.h5 ] && args+=(--resume)
    "${ls_[@]}" "${args[@]}" >/dev/null 2>&1 &
    pid=$!
    sleep "0.$((RANDOM % 6 + 1))$((RANDOM % 10))"
    if kill -9 $pid 2>/dev/null; then kills=$((kills + 1)); fi
    wait $pid 2>/dev/null
    [ -f run.h5 ] && fail "the run finished before 10 kills ($kills); sleep less"
    if [ -f run.h5.checkpoint.h5 ]; then
      "$PY" -c "import h5py; h5py.File('run.h5.checkpoint.h5')['particles/x'][()]" \
        || fail "a half-written checkpoint after kill $kills"
    fi
  done
  args=(dem spread -c k.toml -o run.h5)
  [ -f run.h5.checkpoint.h5 ] && args+=(--resume)
  expect_rc 0 "${ls_[@]}" "${args[@]}"
  "$PY" - <<'PY' || fail "killed-and-resumed run differs from the uninterrupted one"
import h5py, numpy as np
a, b = h5py.File("ref.h5"), h5py.File("run.h5")
def arrays(f):
    out = {}
    f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
    return out
A, B = arrays(a), arrays(b)
assert A.keys() == B.keys(), (sorted(A), sorted(B))
for k in A:
    assert np.array_equal(A[k], B[k]), k
print(len(A), "datasets bit-identical")
PY
  # The temporaries of the killed writers are gone; the finished run left no checkpoint.
  ! ls -a | grep -q '\.tmp-' || { ls -a >&2; fail "stale temporaries left"; }
  no_file run.h5.checkpoint.h5 ;;
*) fail "unknown case $case_name" ;;
esac
