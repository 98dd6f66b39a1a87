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
  # Found by a review of the HDF5 readers: a particle column's length was not checked, and an
  # attribute of several values was read into one double.
  expect_rc 3 "${ls_[@]}" dem depth huge_particles.h5 -o d.h5
  err_has "huge_particles.h5: /particles/x"; err_has "more than the memory budget"; no_file d.h5
  expect_rc 0 "${ls_[@]}" dem depth array_attr.h5 -o d.h5 --window-mm 0.4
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
  # A write that fails after the checks (a name of 250 characters: valid, but its temporary's
  # is too long), for either file: the other one is not left behind.
  long=$(printf 'n%.0s' $(seq 246))
  expect_rc 6 "${ls_[@]}" dem depth one.dump -o out.h5 --tiff "$long.tif" --window-mm 0.5
  no_file out.h5
  expect_rc 6 "${ls_[@]}" dem depth one.dump -o "$long.h5" --tiff out.tif --window-mm 0.5
  no_file out.tif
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
full_disk)
  # Every kind of writer on a full file system (a 64 MiB tmpfs when the test may mount one, else
  # a file-size limit): exit 6 naming the output, no partial file or temporary, the previous
  # output untouched.
  mkdir full
  if [ "$(id -u)" -eq 0 ] && [ -z "${LAYERSCOPE_TEST_NO_MOUNT:-}" ] && mount -t tmpfs -o size=64m tmpfs full 2>/dev/null; then
    trap 'umount "$work/full"; rm -rf "$work"' EXIT
    mode=tmpfs
  else
    echo "not root or no mount: a file-size limit (ulimit -f) stands in for the full disk"
    mode=ulimit
  fi
  mkdir st && "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_1" -o st \
    --baseline-frames 2 --sample-frames 2 --dark-frames 2 >/dev/null 2>&1 || fail "simulate"
  printf 'preset = "quick"\n[particles]\ncount = 300\n[geometry]\nbed_length_mm = 1.5\nwidth_mm = 0.2\nheap_length_mm = 0.6\n[output]\nwindow_mm = 0.8\n' > s.toml
  "${ls_[@]}" dem spread -c s.toml -o sp.h5 --heap heap.h5 >/dev/null 2>&1 || fail "spread"
  mkdir -p full/st
  # name|output(s) to compare|command (each writes under full/)
  writers=(
    "metrics|full/m.json|metrics $set_ --json -o full/m.json"
    "psd|full/p.csv|psd $set_:layer_1 -o full/p.csv"
    "curve|full/c.csv|xray curve -c $FIXTURES/xray/ti64.toml -o full/c.csv"
    "report|full/rep|report $set_ -o full/rep"
    "defects|full/d.csv full/ov|defects $set_:layer_1 -o full/d.csv --overlay full/ov"
    "invert|full/inv.h5|xray invert -c $FIXTURES/xray/ti64.toml --dark st/dark.tif --baseline st/baseline.tif --sample st/sample.tif -o full/inv.h5"
    "simulate|full/st|xray simulate -c $FIXTURES/xray/ti64.toml --truth $set_:layer_1 -o full/st --baseline-frames 2 --sample-frames 2 --dark-frames 2"
    "depth|full/dd.h5 full/dd.tif|dem depth sp.h5 -o full/dd.h5 --tiff full/dd.tif"
    "render|full/r.png|dem render sp.h5 -o full/r.png"
    "spread|full/s.h5|dem spread -c s.toml --heap heap.h5 -o full/s.h5"
    "export|full/deck|dem export-lammps -c s.toml --heap heap.h5 -o full/deck"
  )
  digest() { find "$@" -type f -print0 | sort -z | xargs -0 sha256sum; }
  for w in "${writers[@]}"; do
    IFS='|' read -r name outs cmd <<<"$w"
    # shellcheck disable=SC2086
    expect_rc 0 "${ls_[@]}" $cmd --force
    # shellcheck disable=SC2086
    before=$(digest $outs)
    if [ $mode = tmpfs ]; then
      dd if=/dev/zero of=full/filler bs=64k 2>/dev/null
      # (in the sanitized suite: HDF5 1.10.8 itself leaks 1 KiB when H5Fcreate fails on a full
      # disk, as a bare C program calling H5Fcreate shows; no leak check for these runs)
      # shellcheck disable=SC2086
      ASAN_OPTIONS=${ASAN_OPTIONS:-}:detect_leaks=0 expect_rc 6 "${ls_[@]}" $cmd --force
      err_has "no space left"
    else
      # shellcheck disable=SC2086
      # (no file may grow; messages reach the err file through a pipe, which the limit spares)
      ASAN_OPTIONS=${ASAN_OPTIONS:-}:detect_leaks=0 \
        expect_rc 6 bash -c 'set -o pipefail; trap "" XFSZ; (ulimit -f 0; exec "$@") 2>&1 | cat >&2' \
        _ "${ls_[@]}" $cmd --force
    fi
    named=no
    for o in $outs; do grep -qF "$o" "$work/err" && named=yes; done
    [ $named = yes ] || { cat "$work/err" >&2; fail "$name: the message names none of $outs"; }
    ! grep -q '\.tmp-' "$work/err" || { cat "$work/err" >&2; fail "$name: the message names a temporary"; }
    # shellcheck disable=SC2086
    [ "$(digest $outs)" = "$before" ] || fail "$name: the previous output changed"
    ! find full -name '.*tmp-*' | grep -q . || { find full >&2; fail "$name: temporaries left"; }
    rm -f full/filler
    echo "$name: exit 6, previous output untouched"
  done
  # PLplot lists its drivers through a file in TMPDIR and ends the process when it cannot: a
  # full TMPDIR is an output error naming the figure, before anything is written.
  if [ $mode = tmpfs ]; then
    dd if=/dev/zero of=full/filler bs=64k 2>/dev/null
    TMPDIR=$work/full expect_rc 6 "${ls_[@]}" dem render sp.h5 -o fig.png
    err_has "fig.png: PLplot needs a temporary file in $work/full (TMPDIR)"; no_file fig.png
  fi ;;
concurrent_writers)
  # Two processes settling the same heap: one settles, the other waits and reuses it (the layers
  # spread from it are then identical). Two writing the same output: one wins, the other refuses
  # naming the holder. Nothing is corrupted.
  printf 'preset = "quick"\n[particles]\ncount = 400\n[geometry]\nbed_length_mm = 1.5\nwidth_mm = 0.2\nheap_length_mm = 0.6\n[output]\nwindow_mm = 0.8\n' > c.toml
  "${ls_[@]}" dem spread -c c.toml --heap shared.h5 -o a.h5 2>a.log & pa=$!
  sleep 0.3
  "${ls_[@]}" dem spread -c c.toml --heap shared.h5 -o b.h5 2>b.log & pb=$!
  wait $pa || { cat a.log >&2; fail "first spread"; }
  wait $pb || { cat b.log >&2; fail "second spread"; }
  grep -q "settled heap saved to shared.h5" a.log || { cat a.log >&2; fail "a did not settle"; }
  grep -q "shared.h5: being settled by process $pa; waiting for it" b.log || { cat b.log >&2; fail "b did not wait"; }
  grep -q "reusing the settled heap shared.h5" b.log || { cat b.log >&2; fail "b did not reuse the heap"; }
  "$PY" -c "
import h5py, numpy as np
def depth(f):
    g = h5py.File(f)['layers']
    return g[list(g)[0]]['depth'][()]
a, b = depth('a.h5'), depth('b.h5')
assert np.array_equal(a, b), 'layers from one heap differ'
print('two layers from one heap bit-identical, mean %.2f um' % a.mean())" || fail "layers"
  "${ls_[@]}" dem spread -c c.toml --heap shared.h5 -o same.h5 2>s1.log & p1=$!
  sleep 0.3
  expect_rc 6 "${ls_[@]}" dem spread -c c.toml --heap shared.h5 -o same.h5
  err_has "same.h5: being written (with its checkpoint) by another layerscope process (pid $p1)"
  wait $p1 || { cat s1.log >&2; fail "the first writer of same.h5"; }
  "$PY" -c "import h5py; g = h5py.File('same.h5')['layers']; g[list(g)[0]]['depth'][()]" || fail "same.h5 corrupted"
  # Plain writers: without --force the second refuses (exists), with it one whole file remains.
  for force in "" --force; do
    rm -f m.json
    rcs=""
    for k in 1 2 3 4; do "${ls_[@]}" metrics "$set_" --json -o m.json $force >/dev/null 2>m$k.err & eval "p$k=\$!"; done
    for k in 1 2 3 4; do eval "wait \$p$k"; rcs="$rcs $?"; done
    "$PY" -c "import json; json.load(open('m.json'))" || fail "m.json corrupted ($force)"
    if [ -z "$force" ]; then
      [ "$(echo $rcs | tr ' ' '\n' | grep -c '^0$')" -eq 1 ] || fail "without --force exactly one writer wins: $rcs"
      cat m?.err | grep -q "m.json: exists; refusing to overwrite it" || fail "no refusal message"
    else
      [ "$rcs" = " 0 0 0 0" ] || fail "with --force every writer succeeds: $rcs"
    fi
  done
  ! ls -a | grep -q '\.tmp-\|\.lock$' || { ls -a >&2; fail "temporaries or locks left"; } ;;
*) fail "unknown case $case_name" ;;
esac
