#!/usr/bin/env bash
# CLI behaviour tests, one case per CTest test: bash cases.sh CASE
# Environment (set by tests/CMakeLists.txt): LAYERSCOPE (binary), FIXTURES, PY (/usr/bin/python3),
# HELPERS (this directory).
set -u
case_name=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work" || exit 1
ls_=("$LAYERSCOPE")
set_=$FIXTURES/maps/ti64_set.h5
tif=$FIXTURES/maps/ti64_layer_1.tif

fail() { echo "FAIL: $*" >&2; exit 1; }
# expect_rc CODE CMD...: runs CMD, checks its exit code, keeps stderr in $work/err
expect_rc() {
  local want=$1; shift
  "$@" >"$work/out" 2>"$work/err"
  local rc=$?
  [ "$rc" -eq "$want" ] || { cat "$work/out" "$work/err" >&2; fail "exit code $rc, expected $want: $*"; }
}
err_has() { grep -qF -- "$1" "$work/err" || { cat "$work/err" >&2; fail "stderr lacks '$1'"; }; }
out_has() { grep -qF -- "$1" "$work/out" || { cat "$work/out" >&2; fail "stdout lacks '$1'"; }; }
no_file() { [ ! -e "$1" ] || fail "$1 was written"; }
only_entries() {  # no stray temporaries in the work dir
  local n; n=$(ls -A "$work" | grep -vE '^(out|err)$' | wc -l)
  [ "$n" -eq "$1" ] || { ls -A "$work" >&2; fail "expected $1 entries in the work dir, found $n"; }
}

case $case_name in
version)
  expect_rc 0 "${ls_[@]}" --version
  out_has "layerscope 0."; out_has "git " ;;
help_every_subcommand)
  for sub in metrics psd washboard demo; do
    expect_rc 0 "${ls_[@]}" $sub --help
    out_has "Usage"
  done ;;
unknown_option_exit2)
  expect_rc 2 "${ls_[@]}" metrics --no-such-option "$tif"
  err_has "no-such-option" ;;
metrics_table)
  expect_rc 0 "${ls_[@]}" metrics "$set_"
  out_has "packing fraction"; out_has "skewness g1"; out_has "layer_3" ;;
metrics_json_matches_scipy)
  expect_rc 0 "${ls_[@]}" metrics --json "$set_" "$tif" -o m.json
  "$PY" "$HELPERS/check_metrics_json.py" m.json "$FIXTURES/maps/reference.json" || fail "json vs scipy" ;;
metrics_csv)
  expect_rc 0 "${ls_[@]}" metrics --csv "$set_"
  grep -v '^#' out > rows.csv
  "$PY" - rows.csv <<'PY' || fail "csv"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert len(rows) == 3, rows
assert abs(float(rows[0]["packing_fraction"]) - float(rows[0]["mean_um"]) / 100) < 1e-12
PY
  out_has "# layerscope"; out_has "# input: sha256:" ;;
metrics_set_cdf)
  expect_rc 0 "${ls_[@]}" metrics --set --csv "$set_" --cdf cdf.csv -o s.csv
  grep -q '^set_mean,' s.csv || fail "no set_mean row"
  "$PY" - cdf.csv "$set_" <<'PY' || fail "cdf band"
import sys, numpy as np, h5py
# genfromtxt(names=True) would take the first '#' line as the header: drop the preamble first.
d = np.genfromtxt([l for l in open(sys.argv[1]) if not l.startswith("#")], delimiter=",", names=True)
f = h5py.File(sys.argv[2])
t = d["t_um"]
assert t[0] == 0 and abs(t[1] - t[0] - 0.5) < 1e-12 and abs(t[-1] - 200) < 1e-9   # 0..2 h0, 0.5 um
F = []
for name in ("layer_1", "layer_2", "layer_3"):
    g = f["layers"][name]
    v = g["depth"][...][g["valid"][...].astype(bool)]
    F.append((v[None, :] <= t[:, None]).mean(axis=1))
F = np.array(F)
mean, sd = F.mean(axis=0), F.std(axis=0, ddof=1)
assert np.allclose(d["cdf_mean"], mean, atol=1e-12), abs(d["cdf_mean"] - mean).max()
assert np.allclose(d["cdf_sd"], sd, atol=1e-12)
assert np.allclose(d["cdf_lower"], np.clip(mean - 3 * sd, 0, 1), atol=1e-12)
assert np.allclose(d["cdf_upper"], np.clip(mean + 3 * sd, 0, 1), atol=1e-12)
PY
  ;;
metrics_missing_file)
  expect_rc 3 "${ls_[@]}" metrics nope.h5
  err_has "nope.h5: no such file" ;;
metrics_not_a_map)
  echo "hello" > notes.txt
  expect_rc 3 "${ls_[@]}" metrics notes.txt
  err_has "notes.txt: neither an HDF5 nor a TIFF file" ;;
metrics_nonfloat_tiff)
  "$PY" -c "import numpy as np, tifffile; tifffile.imwrite('u16.tif', np.zeros((8, 8), np.uint16))"
  expect_rc 3 "${ls_[@]}" metrics u16.tif --pixel-size-um 15.5
  err_has "u16.tif"; err_has "expected one 32-bit float sample" ;;
metrics_h5_without_depth)
  "$PY" -c "import h5py; f = h5py.File('x.h5', 'w'); g = f.create_group('layers/l1'); g.attrs['pixel_size_um'] = 15.5; g['other'] = [1, 2]"
  expect_rc 3 "${ls_[@]}" metrics x.h5
  err_has "x.h5"; err_has "no dataset 'depth'"
  "$PY" -c "import h5py; f = h5py.File('y.h5', 'w'); f['data'] = [1, 2]"
  expect_rc 3 "${ls_[@]}" metrics y.h5
  err_has "no group '/layers'" ;;
metrics_nan_pixels)
  "$PY" -c "
import numpy as np, tifffile
a = np.ones((8, 8), np.float32); a[2, 3] = np.nan
tifffile.imwrite('nan.tif', a, imagej=True, resolution=(1/15.5, 1/15.5), metadata={'unit': 'um'})"
  expect_rc 3 "${ls_[@]}" metrics nan.tif
  err_has "nan.tif"; err_has "row 2, column 3"; err_has "--mask-nonfinite"
  expect_rc 0 "${ls_[@]}" metrics nan.tif --mask-nonfinite
  out_has "63/64" ;;
metrics_tiny_map)
  "$PY" -c "import numpy as np, tifffile; tifffile.imwrite('tiny.tif', np.ones((3, 8), np.float32))"
  expect_rc 3 "${ls_[@]}" metrics tiny.tif --pixel-size-um 15.5
  err_has "3×8"; err_has "at least 4×4" ;;
metrics_set_mixed_shapes)
  "$PY" -c "import numpy as np, tifffile; tifffile.imwrite('small.tif', np.ones((8, 8), np.float32))"
  expect_rc 3 "${ls_[@]}" metrics --set "$tif" small.tif --pixel-size-um 15.5
  err_has "mixes shapes"; err_has "small.tif" ;;
metrics_set_mixed_pixel_sizes)
  "$PY" -c "
import numpy as np, tifffile
a = tifffile.imread('$tif')
tifffile.imwrite('p10.tif', a, imagej=True, resolution=(0.1, 0.1), metadata={'unit': 'um'})"
  expect_rc 3 "${ls_[@]}" metrics --set "$tif" p10.tif
  err_has "mixes pixel sizes"; err_has "p10.tif" ;;
metrics_no_overwrite)
  echo keep > m.txt
  expect_rc 6 "${ls_[@]}" metrics "$tif" -o m.txt
  err_has "m.txt: exists"; [ "$(cat m.txt)" = keep ] || fail "m.txt overwritten"
  expect_rc 6 "${ls_[@]}" metrics --set "$set_" --cdf cdf.csv -o m.txt
  no_file cdf.csv
  expect_rc 0 "${ls_[@]}" metrics "$tif" -o m.txt --force
  grep -q "packing fraction" m.txt || fail "not replaced"
  only_entries 1 ;;
metrics_zero_pixel_size)
  expect_rc 2 "${ls_[@]}" metrics "$tif" --pixel-size-um 0
  err_has "pixel-size-um"
  expect_rc 2 "${ls_[@]}" metrics "$tif" --pixel-size-um -3
  "$PY" -c "import numpy as np, tifffile; tifffile.imwrite('nores.tif', np.ones((8, 8), np.float32))"
  expect_rc 3 "${ls_[@]}" metrics nores.tif
  err_has "nores.tif: no pixel size" ;;
psd_csv_sums_to_variance)
  expect_rc 0 "${ls_[@]}" psd "$set_:layer_1" -o p.csv
  "$PY" "$HELPERS/check_psd_csv.py" p.csv "$set_" layer_1 || fail "psd csv vs numpy" ;;
psd_store_h5py)
  cp "$set_" s.h5
  expect_rc 0 "${ls_[@]}" psd s.h5 --store --window hann -o p.csv
  "$PY" - s.h5 <<'PY' || fail "h5py"
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1])
for name in ("layer_1", "layer_2", "layer_3"):
    g = f["layers"][name]
    assert g.attrs["NX_class"] == "NXdata" and g.attrs["signal"] == "depth"
    assert list(g.attrs["axes"]) == ["y", "x"]
    assert g["depth"].attrs["units"] == "um"
    r = g["psd/radial"]
    assert r["f_centre"].attrs["units"] == "1/mm" and r["variance"].attrs["units"] == "um^2"
    assert g["psd"].attrs["config_window"] == "hann"
    assert np.all(np.diff(r["f_lo"][...]) > 0)
    assert r["cells"].dtype == np.uint64
PY
  ;;
psd_store_refuses_twice)
  cp "$set_" s.h5
  expect_rc 0 "${ls_[@]}" psd s.h5:layer_2 --store -o p1.csv
  sum=$(sha256sum s.h5)
  expect_rc 6 "${ls_[@]}" psd s.h5:layer_2 --store -o p2.csv
  err_has "psd exists"
  [ "$(sha256sum s.h5)" = "$sum" ] || fail "s.h5 changed"
  no_file p2.csv
  expect_rc 4 "${ls_[@]}" psd "$tif" --store
  err_has "--store needs an HDF5" ;;
washboard_prediction)
  expect_rc 0 "${ls_[@]}" washboard --traverse-mm-s 50 --rpm 250 --runout-um 15 --packing-fraction 0.5 \
    --diameter-mm 20 --sim-diameter-mm 10
  out_has "frequency f0        0.08333 mm^-1"; out_has "period              12 mm"
  out_has "depth amplitude A   3.75 um"; out_has "variance A^2/2      7.031 um^2"
  out_has "10 mm roller at 500 rpm" ;;
washboard_detection)
  expect_rc 0 "${ls_[@]}" washboard --map "$set_:layer_1" --packing-fraction 0.5 --json -o w.json
  "$PY" - w.json <<'PY' || fail "detection"
import json, sys
j = json.load(open(sys.argv[1]))
p, d = j["prediction"], j["detection"]
assert abs(p["frequency_per_mm"] - 1 / 12) < 1e-12          # from the map's metadata
assert d["resolvable"] and d["map_length_mm"] > 12
assert "leakage" in d["note"]                                 # 12.4 mm < 3 periods
# The fixture carries a 3.75 um washboard; leakage and the random field blur it, but the band
# variance is of the order of A^2/2 = 7.03 um^2.
assert 2.0 < d["band_variance_um2"] < 40.0, d
PY
  ;;
washboard_bad_rpm)
  expect_rc 4 "${ls_[@]}" washboard --traverse-mm-s 50 --rpm 0 --runout-um 15 --packing-fraction 0.5
  err_has "--rpm is required"
  expect_rc 4 "${ls_[@]}" washboard --traverse-mm-s 50 --rpm 250 --runout-um 15
  err_has "--packing-fraction" ;;
demo_writes_tables)
  expect_rc 0 "${ls_[@]}" demo --fixtures "$FIXTURES"
  out_has "packing fraction"; out_has "washboard"
  for f in summary.txt summary.csv cdf_band.csv psd.csv provenance.json; do
    [ -s layerscope-demo/$f ] || fail "missing layerscope-demo/$f"
  done
  "$PY" -c "import json; j = json.load(open('layerscope-demo/provenance.json')); assert j['inputs'][0]['sha256'].startswith('sha256:')" \
    || fail "provenance" ;;
demo_refuses_existing)
  mkdir layerscope-demo; echo keep > layerscope-demo/mine.txt
  expect_rc 6 "${ls_[@]}" demo --fixtures "$FIXTURES"
  err_has "use --force"
  [ "$(cat layerscope-demo/mine.txt)" = keep ] || fail "user file touched"
  expect_rc 0 "${ls_[@]}" demo --fixtures "$FIXTURES" --force
  no_file layerscope-demo/mine.txt
  only_entries 1 ;;
*)
  fail "unknown case $case_name" ;;
esac
echo "ok: $case_name"
