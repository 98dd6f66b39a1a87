#!/usr/bin/env bash
# CLI behaviour tests, one case per CTest test: bash cases.sh CASE
# Environment (set by tests/CMakeLists.txt): LAYERSCOPE (binary), FIXTURES, PY (/usr/bin/python3),
# HELPERS (this directory).
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

case $case_name in
version)
  expect_rc 0 "${ls_[@]}" --version
  out_has "layerscope 0."; out_has "git " ;;
help_every_subcommand)
  for sub in metrics psd washboard report demo dem "dem spread" "dem depth" sweep "sweep plan" \
      "sweep run" "sweep slurm" "sweep parallel" "sweep status" "sweep collect"; do
    # shellcheck disable=SC2086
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
report_fixture_study)
  expect_rc 0 "${ls_[@]}" report "$FIXTURES/studies/ti64_set.toml" -o rep
  out_has "39 figures"
  "$PY" "$HELPERS/check_report.py" rep "$set_" || fail "report vs numpy"
  only_entries 1 ;;
report_in_browser)
  # The report's index opened by Debian's headless chromium: its #selftest (images loaded, no
  # script error, the layer table sorts, the map readout) checked here, the readout against h5py,
  # every link and script resolved to a file of the report; a 1400 px screenshot is kept.
  command -v chromium >/dev/null || { echo "SKIPPED: chromium is not installed" >&2; exit 77; }
  expect_rc 0 "${ls_[@]}" report "$FIXTURES/studies/ti64_set.toml" -o rep
  url="file://$work/rep/index.html"
  chrome=(chromium --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --enable-logging=stderr --v=0)
  "${chrome[@]}" --virtual-time-budget=15000 --dump-dom "$url#selftest" >dom.html 2>chrome.err || fail "chromium"
  if grep -E "Uncaught|CONSOLE.*(Error|error)" chrome.err; then fail "script errors in the page"; fi
  "$PY" - "$set_" <<'PY' || fail "browser self-test"
import h5py, json, os, re, sys
from html.parser import HTMLParser
dom = open("dom.html").read()
res = json.loads(re.search(r'<pre id="selftest">(.*?)</pre>', dom, re.S).group(1).replace("&quot;", '"'))
assert res["errors"] == [], res["errors"]
assert res["images"] > 10 and res["images_loaded"] == res["images"], res
assert res["sorted"], res
r = res["readout"]
m = re.search(r"effective depth = ([0-9.e+-]+) .*\(row (\d+), column (\d+)\)", r["text"])
assert m, r
row, col = int(m.group(2)), int(m.group(3))
assert (row, col) == (r["row"], r["col"]), r
layer = r["map"][len("map_"):]
ref = float(h5py.File(sys.argv[1])["layers"][layer]["depth"][row, col])
assert abs(float(m.group(1)) - ref) <= 1e-5 * abs(ref), (m.group(1), ref)
class Links(HTMLParser):
    refs = []
    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k in ("href", "src") and v and not v.startswith("#"):
                self.refs.append(v)
p = Links()
p.feed(open("rep/index.html").read())
missing = [u for u in p.refs if not os.path.isfile(os.path.join("rep", u))]
assert not missing and len(p.refs) > 50, (missing, len(p.refs))
for sec in ["layers", "maps", "cdf", "psd", "sweeps", "tables"]:
    assert f'id="{sec}"' in dom and f'href="#{sec}"' in dom, sec
print(f"ok: {res['images']} images loaded, {len(p.refs)} links resolve, readout {r['text']}")
PY
  mkdir -p "${ARTIFACTS:-$work}"
  "${chrome[@]}" --window-size=1400,2400 --screenshot="${ARTIFACTS:-$work}/report_1400.png" "$url" 2>/dev/null || fail "screenshot"
  [ -s "${ARTIFACTS:-$work}/report_1400.png" ] || fail "no screenshot" ;;
report_refuses_bad_input)
  # an unknown key: exit 4, the key and line named, nothing written
  sed 's/^band_sigma = 3.0$/band_sigma = 3.0\nbandwidth = 2/' "$FIXTURES/studies/ti64_set.toml" > bad.toml
  sed -i "s|\.\./maps/|$FIXTURES/maps/|" bad.toml
  expect_rc 4 "${ls_[@]}" report bad.toml -o rep
  err_has "unknown key 'study.bandwidth' (line 8)"
  no_file rep
  # a layer the file lacks: exit 4, naming the manifest's layer entry and the layer
  sed "s|\.\./maps/|$FIXTURES/maps/|; s/layer_3/layer_9/" "$FIXTURES/studies/ti64_set.toml" > bad2.toml
  expect_rc 4 "${ls_[@]}" report bad2.toml -o rep
  err_has "layers[2]"; err_has "layer_9"
  no_file rep
  # an existing directory is kept unless --force
  mkdir rep; echo keep > rep/mine.txt
  expect_rc 6 "${ls_[@]}" report "$FIXTURES/studies/ti64_set.toml" -o rep --formats png
  err_has "use --force"
  [ "$(cat rep/mine.txt)" = keep ] || fail "user file touched"
  expect_rc 0 "${ls_[@]}" report "$FIXTURES/studies/ti64_set.toml" -o rep/ --formats png --force
  out_has "figures in rep/ "
  no_file rep/mine.txt; [ -s rep/map_layer_1.png ] || fail "no map figure"; no_file rep/map_layer_1.svg
  # --pixel-size-um belongs to maps on the command line, not to a manifest
  expect_rc 4 "${ls_[@]}" report "$FIXTURES/studies/ti64_set.toml" --pixel-size-um 15.5 -o rep3
  err_has "pixel_size_um"; no_file rep3
  only_entries 3 ;;
report_maps_on_command_line)
  expect_rc 0 "${ls_[@]}" report "$set_" --formats svg -o r
  out_has "3 layers"
  for f in summary.csv cdf_all.csv cdf_all.svg map_layer_3.svg psd_layer_1.svg index.html; do
    [ -s r/$f ] || fail "missing r/$f"
  done
  # the TIFF's resolution tags give 15.5000005 um, refused beside 15.5 um in one group ...
  expect_rc 4 "${ls_[@]}" report "$set_:layer_2" "$tif" -o r2
  err_has "map 2 on the command line"; err_has "15.5000005"
  no_file r2
  # ... unless its pixel size is given
  expect_rc 0 "${ls_[@]}" report "$set_:layer_2" "$tif" --pixel-size-um 15.5 --no-maps -o r2
  no_file r2/map_layer_2.png; [ -s r2/cdf_all.pdf ] || fail "no CDF figure"
  only_entries 2 ;;
demo_writes_tables)
  expect_rc 0 "${ls_[@]}" demo --fixtures "$FIXTURES"
  out_has "packing fraction"; out_has "washboard"; out_has "dem_low_gamma"; out_has "dem_high_gamma"
  for f in summary.txt summary.csv cdf_band.csv psd.csv provenance.json dem_low_gamma.h5 \
    dem_high_gamma.h5 xray_layer.h5 study.toml report/index.html report/map_dem_low_gamma.png \
    report/unc_xray_layer_1.pdf report/sweep_coverage.svg report/sweep_coverage.csv; do
    [ -s layerscope-demo/$f ] || fail "missing layerscope-demo/$f"
  done
  "$PY" "$HELPERS/check_spread.py" layerscope-demo/dem_low_gamma.h5 layerscope-demo/dem_high_gamma.h5 \
    || fail "demo DEM layers"
  "$PY" -c "import json; j = json.load(open('layerscope-demo/provenance.json')); assert j['inputs'][0]['sha256'].startswith('sha256:')" \
    || fail "provenance" ;;
demo_refuses_existing)
  mkdir layerscope-demo; echo keep > layerscope-demo/mine.txt
  expect_rc 6 "${ls_[@]}" demo --fixtures "$FIXTURES"
  err_has "use --force"
  [ "$(cat layerscope-demo/mine.txt)" = keep ] || fail "user file touched"
  # (the DEM runs are exercised by demo_writes_tables; here only the replacement)
  expect_rc 0 "${ls_[@]}" demo --fixtures "$FIXTURES" --force --skip-dem
  no_file layerscope-demo/mine.txt
  only_entries 1 ;;
xray_help)
  expect_rc 0 "${ls_[@]}" xray --help
  for sub in invert simulate spectrum curve gain; do
    expect_rc 0 "${ls_[@]}" xray $sub --help
    out_has "Usage"
  done ;;
xray_curve_matches_python)
  expect_rc 0 "${ls_[@]}" xray curve -c "$FIXTURES/xray/ti64.toml" --step-um 20 --max-um 400 -o c.csv
  "$PY" "$HELPERS/check_xray_curve.py" c.csv || fail "independent forward model" ;;
xray_spectrum_csv)
  expect_rc 0 "${ls_[@]}" xray spectrum -c "$FIXTURES/xray/ti64.toml" -o s.csv
  "$PY" - s.csv <<'PY' || fail "spectrum"
import sys, numpy as np
d = np.genfromtxt([l for l in open(sys.argv[1]) if not l.startswith("#")], delimiter=",", names=True, dtype=None, encoding="utf-8")
assert d["energy_kev"].max() <= 50.0 and (d["kind"] == "continuum").all()
assert d["tube_photons"][d["energy_kev"] == 50.0][0] == 0.0
assert (d["after_filters_photons"] <= d["tube_photons"]).all()
PY
  ;;
xray_roundtrip_cli)
  expect_rc 0 "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_1" -o . --seed 7
  expect_rc 6 "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_1" -o .
  expect_rc 0 "${ls_[@]}" xray invert -c "$FIXTURES/xray/ti64.toml" --dark dark.tif --baseline baseline.tif \
    --sample sample.tif -o layer.h5 --tiff layer.tif
  out_has "median uncertainty"
  "$PY" - layer.h5 "$set_" <<'PY' || fail "inverted layer"
import sys, h5py, numpy as np
g = h5py.File(sys.argv[1])["layers/layer"]
t = h5py.File(sys.argv[2])["layers/layer_1/depth"][...]
d, s, v = g["depth"][...], g["uncertainty"][...], g["valid"][...].astype(bool)
assert g.attrs["source"] == "xray" and g.attrs["material"] == "Ti-6Al-4V"
assert "[powder]" in g.attrs["provenance_config"]
# Every input's digest, taken while its frames were summed, equals xxhsum's XXH128 of the file.
import subprocess
lines = g.attrs["provenance_input_checksums"].strip().split("\n")
assert [l.split("  ")[1] for l in lines] == ["dark.tif", "baseline.tif", "sample.tif"], lines
for l in lines:
    digest, f = l.split("  ")
    ref = subprocess.run(["xxhsum", "-H2", f], capture_output=True, text=True, check=True).stdout.split()[0]
    assert digest == "xxh128:" + ref, (digest, ref)
assert g["uncertainty"].attrs["units"] == "um"
e = (d - t)[v]
assert v.sum() == v.size, v.sum()
assert abs(e.mean()) < 0.2, e.mean()
r = np.sqrt((e ** 2).mean()) / np.sqrt((s[v] ** 2).mean())
assert 0.8 < r < 1.2, r
PY
  expect_rc 0 "${ls_[@]}" metrics layer.h5 layer.tif
  out_has "3*median(sigma)" ;;
xray_budget_matches_python)
  expect_rc 0 "${ls_[@]}" xray budget -c "$FIXTURES/xray/ti64.toml" -o b.csv --figure b.png
  out_has "combined standard uncertainty"; out_has "source.take_off_angle_deg"
  [ -s b.png ] || fail "no figure"
  "$PY" "$HELPERS/check_xray_budget.py" b.csv || fail "budget against the independent model"
  expect_rc 6 "${ls_[@]}" xray budget -c "$FIXTURES/xray/ti64.toml" -o b.csv
  err_has "exists" ;;
xray_budget_bad_input)
  base='[powder]\ncomposition = { Ti = 0.9, Al = 0.06, V = 0.04 }\ndensity_g_cm3 = 4.43\n'
  printf "$base"'[uncertainty.source]\ntake_off_angle_deg = [25, 35]\n' > excl.toml
  expect_rc 4 "${ls_[@]}" xray budget -c excl.toml -o b.csv
  err_has "'uncertainty.source.take_off_angle_deg' = [25, 35] excludes the nominal value 20"; no_file b.csv
  printf "$base"'[uncertainty.source]\nspin_rate = [0, 1]\n' > unk.toml
  expect_rc 4 "${ls_[@]}" xray budget -c unk.toml -o b.csv
  err_has "'uncertainty.source.spin_rate' is not an input the budget can vary"; no_file b.csv
  expect_rc 4 "${ls_[@]}" xray budget -c "$FIXTURES/xray/ti64.toml" --depths 50,2000 -o b.csv
  err_has "depth 2000 um is outside"; no_file b.csv ;;
xray_calibrate_cli)
  # Transmissions through 10..600 um of Ti-6Al-4V from a config with a 30 deg take-off angle and
  # a 0.5 mm Al filter (`xray curve`), with 1e-4 noise: the fit recovers a config whose own curve
  # matches the wedge to chi2/dof < 2; three points for two parameters are refused.
  sed 's/^take_off_angle_deg = 20.0 /take_off_angle_deg = 30.0 /' "$FIXTURES/xray/ti64.toml" > truth.toml
  printf '\n[[filters]]\nmaterial = "Al"\nthickness_um = 500.0\n' >> truth.toml
  expect_rc 0 "${ls_[@]}" xray curve -c truth.toml --step-um 10 --max-um 600 -o t.csv
  "$PY" - <<'PY' || fail "wedge"
import numpy as np
d = np.genfromtxt([l for l in open("t.csv") if not l.startswith("#")], delimiter=",", names=True)
rng = np.random.default_rng(4)
with open("wedge.csv", "w") as f:
    f.write("# simulated step wedge\nthickness_um,transmission,sigma\n")
    for t, T in zip(d["depth_um"][1:], d["transmission"][1:]):
        f.write(f"{t},{T + rng.normal(0, 1e-4)},1e-4\n")
with open("short.csv", "w") as f:
    f.write("thickness_um,transmission,sigma\n10,0.97,0.01\n20,0.94,0.01\n")
PY
  expect_rc 0 "${ls_[@]}" xray calibrate -c "$FIXTURES/xray/ti64.toml" --step-wedge wedge.csv -o fitted.toml
  out_has "converged"; out_has "chi2"; err_has "nearly degenerate"
  expect_rc 0 "${ls_[@]}" xray curve -c fitted.toml --step-um 10 --max-um 600 -o f.csv
  "$PY" - <<'PY' || fail "fitted curve"
import numpy as np
w = np.genfromtxt([l for l in open("wedge.csv") if not l.startswith("#")], delimiter=",", names=True)
f = np.genfromtxt([l for l in open("f.csv") if not l.startswith("#")], delimiter=",", names=True)
chi2 = np.sum(((f["transmission"][1:] - w["transmission"]) / w["sigma"]) ** 2) / (len(w) - 2)
assert chi2 < 2.0, chi2
PY
  expect_rc 3 "${ls_[@]}" xray calibrate -c "$FIXTURES/xray/ti64.toml" --step-wedge short.csv --fit source.take_off_angle_deg,filter.al_um,detector.thickness_um -o f2.toml
  err_has "2 step-wedge points for 3 parameters; at least 4 are needed"; no_file f2.toml
  printf 'thickness_um,transmission,sigma\n10,0.9,0\n' > zero.csv
  expect_rc 3 "${ls_[@]}" xray calibrate -c "$FIXTURES/xray/ti64.toml" --step-wedge zero.csv
  err_has "zero.csv: line 2: sigma must be > 0" ;;
xray_invert_systematics)
  "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_2" -o . >/dev/null 2>&1 || fail "simulate"
  expect_rc 0 "${ls_[@]}" xray invert -c "$FIXTURES/xray/ti64.toml" --dark dark.tif --baseline baseline.tif --sample sample.tif -o l.h5 --systematics
  out_has "systematic bound"
  expect_rc 0 "${ls_[@]}" metrics l.h5 --json -o m.json
  expect_rc 0 "${ls_[@]}" xray budget -c "$FIXTURES/xray/ti64.toml" --depths 10,50,100 -o b.csv
  "$PY" - <<'PY' || fail "systematic grid"
import csv, h5py, json, numpy as np
g = h5py.File("l.h5")["layers/layer"]
d, s, v = g["depth"][()], g["systematic"][()], g["valid"][()] == 1
assert g["systematic"].attrs["units"] in (b"um", "um")
m = json.load(open("m.json"))
m = m["layers"][0]
assert abs(m["mean_systematic_um"] - s[v].astype(np.float64).mean()) < 1e-6 * max(1, s[v].mean())
sig = g["uncertainty"][()][v].astype(np.float64)
assert abs(m["mean_statistical_um"] - np.sqrt((sig ** 2).sum()) / v.sum()) < 1e-9
# The per-pixel bound at the budget's depths equals its rss_bound (linear interpolation between
# 33 points: within 1 % where the bound is curved).
rows = {float(r["depth_um"]): float(r["bound_um"]) for r in csv.DictReader(l for l in open("b.csv") if not l.startswith("#")) if r["input"] == "rss_bound"}
for depth, bound in rows.items():
    near = v & (np.abs(d - depth) < 0.05)
    if near.any():
        assert np.allclose(s[near], bound, rtol=0.01, atol=0.01), (depth, s[near][:3], bound)
PY
  ;;
counts_do_not_wrap)
  # A negative or huge count is refused before anything is allocated or written.
  expect_rc 2 "${ls_[@]}" dem spread --preset quick --particles -5 -o a.h5
  err_has "--particles"; no_file a.h5
  expect_rc 2 "${ls_[@]}" dem spread --preset quick --particles 99999999999 -o a.h5
  err_has "--particles"; no_file a.h5
  expect_rc 2 "${ls_[@]}" dem spread --preset quick --seed -1 -o a.h5
  err_has "--seed"; no_file a.h5
  expect_rc 2 "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_1" -o . --sample-frames -3
  err_has "--sample-frames"; no_file sample.tif
  printf 'preset = "quick"\n[particles]\ncount = 5000000000\n' > big.toml
  expect_rc 4 "${ls_[@]}" dem spread -c big.toml -o a.h5
  err_has "'particles.count' = 5000000000; expected an integer in 1..20000000"; no_file a.h5 ;;
xray_bad_config)
  printf '[powder]\ncomposition = { Ti = 1.0 }\ndensity_g_cm3 = 4.5\n[source]\nkvp = 50\n' > bad.toml
  "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_2" -o . >/dev/null 2>&1 || fail "simulate"
  expect_rc 4 "${ls_[@]}" xray invert -c bad.toml --dark dark.tif --baseline baseline.tif --sample sample.tif -o l.h5
  err_has "bad.toml: unknown key 'source.kvp'"
  no_file l.h5 ;;
xray_missing_stack)
  "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_2" -o . >/dev/null 2>&1 || fail "simulate"
  expect_rc 3 "${ls_[@]}" xray invert -c "$FIXTURES/xray/ti64.toml" --dark dark.tif --baseline baseline.tif --sample nope.tif -o l.h5
  err_has "nope.tif: no such file"
  no_file l.h5
  echo "text" > fake.tif
  expect_rc 3 "${ls_[@]}" xray invert -c "$FIXTURES/xray/ti64.toml" --dark dark.tif --baseline fake.tif --sample sample.tif -o l.h5
  err_has "fake.tif: not a readable TIFF"
  no_file l.h5 ;;
xray_gain_cli)
  for lv in 40 400 4000 30000; do
    mkdir "l$lv"
    "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "$set_:layer_1" -o "l$lv" --flat-level-dn $lv \
      --baseline-frames 2 --sample-frames 1 --dark-frames 4 --seed $lv >/dev/null 2>&1 || fail "simulate $lv"
  done
  expect_rc 0 "${ls_[@]}" xray gain --dark l40/dark.tif --flats l40/baseline.tif l400/baseline.tif l4000/baseline.tif l30000/baseline.tif --json
  "$PY" -c "import json,sys; j=json.load(open('$work/out')); assert abs(j['gain_dn_per_quantum']-2.0)<0.05, j; assert abs(j['read_noise_dn']-5.0)<0.5, j" || fail "gain" ;;
dem_depth_hand_dump)
  # Three spheres (µm): one inside, one across the y = 0 boundary, one across y = 93 (6 px).
  cat > hand.dump <<'DUMP'
ITEM: UNITS
micro
ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
1
ITEM: BOX BOUNDS pp pp ff
0 186
0 93
0 200
ITEM: ATOMS id x y z radius
1 10 10 10 5
ITEM: UNITS
micro
ITEM: TIMESTEP
42
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS pp pp ff
0 186
0 93
0 200
ITEM: ATOMS id type x y z radius
2 1 60.3 3.1 14 14
1 1 100 50 20 20
3 1 140.7 88.2 11 11
DUMP
  expect_rc 0 "${ls_[@]}" dem depth hand.dump -o hand.h5 --window-x-mm 0,0.186
  out_has "3 particles"; out_has "periodic in y (0.093 mm)"
  "$PY" "$HELPERS/check_depth_map.py" hand.dump hand.h5 --volume-check || fail "hand map vs numpy"
  gzip -c hand.dump > hand.dump.gz
  expect_rc 0 "${ls_[@]}" dem depth hand.dump.gz -o gz.h5 --window-x-mm 0,0.186
  printf 'x,y,z,r\n100,50,20,20\n60.3,3.1,14,14\n140.7,88.2,11,11\n' > hand.csv
  expect_rc 0 "${ls_[@]}" dem depth hand.csv --units um -o csv.h5 --window-x-mm 0,0.186 --y-range-mm 0,0.093 --periodic-y yes
  "$PY" - <<'PY' || fail "gz and csv differ from the plain dump"
import h5py, numpy as np
a, b, c = (h5py.File(f)["layers/dem/depth"][()] for f in ("hand.h5", "gz.h5", "csv.h5"))
assert a.shape == (6, 12), a.shape
assert np.array_equal(a, b) and np.array_equal(a, c)
PY
  awk '/^ITEM: UNITS/ {getline; next} {print}' hand.dump > nounits.dump
  expect_rc 4 "${ls_[@]}" dem depth nounits.dump -o n.h5
  err_has "give --units"; no_file n.h5
  expect_rc 3 "${ls_[@]}" dem depth hand.dump --timestep 7 -o n.h5
  err_has "no snapshot with timestep 7 in the dump (found: 0, 42)"; no_file n.h5 ;;
dem_depth_lammps)
  command -v lmp >/dev/null || { echo "lmp not installed: skipped"; exit 77; }
  lmp -in "$HELPERS/../dem/lammps/tiny_pour.in" -var out pour.dump -log none -screen none \
    || fail "lammps run"
  expect_rc 0 "${ls_[@]}" dem depth pour.dump -o pour.h5 --nominal-um 100
  out_has "375 particles"; out_has "(timestep 20000)"
  "$PY" "$HELPERS/check_depth_map.py" pour.dump pour.h5 || fail "lammps map vs numpy" ;;
dem_spread_quick_cohesion)
  expect_rc 0 "${ls_[@]}" dem spread --preset quick --heap heap.h5 --surface-energy-mj-m2 0.02 -o low.h5
  out_has "packing fraction"
  expect_rc 0 "${ls_[@]}" dem spread --preset quick --heap heap.h5 --surface-energy-mj-m2 2.56 -o high.h5
  err_has "reusing the settled heap"
  "$PY" "$HELPERS/check_spread.py" low.h5 high.h5 || fail "spread checks"
  "$PY" "$HELPERS/check_depth_map.py" low.h5 low.h5 || fail "spread map vs its particles"
  expect_rc 0 "${ls_[@]}" defects low.h5 high.h5 --json -o defects.json
  "$PY" - <<'PY' || fail "defects of the quick layers"
import h5py, json, numpy as np
d = {l["map"].split(":")[0]: l for l in json.load(open("defects.json"))["layers"]}
bare = {}
for f in ("low.h5", "high.h5"):
    t = h5py.File(f)["layers/dem_quick/depth"][()]
    bare[f] = (t <= 0).mean()
    assert abs(d[f]["bare_patches"]["area_fraction"] - bare[f]) < 1e-12, (f, d[f]["bare_patches"], bare[f])
assert bare["high.h5"] > bare["low.h5"], bare
print("bare area fraction low", bare["low.h5"], "high", bare["high.h5"],
      "streaks low", d["low.h5"]["streaks"]["count"], "high", d["high.h5"]["streaks"]["count"])
PY
  expect_rc 0 "${ls_[@]}" dem depth low.h5 -o again.h5 --name dem_quick
  "$PY" -c "import h5py, numpy as np; a, b = (h5py.File(f)['layers/dem_quick/depth'][()] for f in ('low.h5', 'again.h5')); assert np.array_equal(a, b)" \
    || fail "dem depth of the spread output differs from its map"
  expect_rc 6 "${ls_[@]}" dem spread --preset quick --heap heap.h5 -o low.h5
  err_has "use --force" ;;
dem_repose_monotone)
  # The angle rises with the surface energy; a frictionless, cohesionless heap spreads flat.
  cfg=$HELPERS/../dem/repose_box.toml
  for g in 0 0.02 0.08; do
    expect_rc 0 "${ls_[@]}" dem repose -c "$cfg" --surface-energy-mj-m2 $g -o r$g.h5 --json
    cp "$work/out" r$g.json
  done
  printf '[contact]\nfriction = 0\nrolling_model = "none"\n' | cat "$cfg" - > smooth.toml
  expect_rc 0 "${ls_[@]}" dem repose -c smooth.toml --surface-energy-mj-m2 0 -o smooth.h5 --json
  cp "$work/out" smooth.json
  "$PY" - <<'PY' || fail "angles of repose"
import json, h5py, numpy as np
a = [json.load(open("r%s.json" % g))["angle_deg"] for g in ("0", "0.02", "0.08")]
print("angle of repose at 0, 0.02, 0.08 mJ/m²: %.2f, %.2f, %.2f°" % tuple(a))
assert a[0] < a[1] < a[2], a
s = json.load(open("smooth.json"))["angle_deg"]
print("frictionless, cohesionless: %.2f°" % s)
assert s < 5, s
# The file: the angles and a profile whose flanks (recomputed here with numpy from the stored
# particles) give the stored angle.
f = h5py.File("r0.02.h5"); g = f["repose"]
assert abs(g.attrs["angle_deg"] - a[1]) < 1e-9
assert len(g["flank_angles_deg"]) == 2 * g.attrs["strips"]
x, y, z, r = (f["particles"][k][()] for k in ("x", "y", "z", "radius"))
bin_, axis = g.attrs["bin_m"], g.attrs["axis_x_m"]
n = len(g["profile_x_m"]); x0 = axis - 0.5 * n * bin_
ly = 0.25e-3; strips = int(g.attrs["strips"])
h = np.zeros((strips, n))
b = np.floor((x - x0) / bin_).astype(int); ok = (b >= 0) & (b < n)
s_ = np.minimum((np.mod(y, ly) / ly * strips).astype(int), strips - 1)
np.maximum.at(h, (s_[ok], b[ok]), (z + r)[ok])
mean = h.mean(axis=0)
assert np.allclose(mean, g["profile_height_m"][()], atol=1e-15)
angles = []
for d in (-1, 1):
    p = int(np.argmax(mean)); top = mean[p]; band = []
    k = p
    while 0 <= k < n and mean[k] >= 0.2 * top:
        if mean[k] <= 0.8 * top: band.append(k)
        k += d
    dist = (x0 + (np.array(band) + 0.5) * bin_ - axis) * d
    for row in h:
        angles.append(np.degrees(np.arctan(-np.polyfit(dist, row[band], 1)[0])))
assert np.allclose(angles, g["flank_angles_deg"][()], atol=1e-9), (angles, g["flank_angles_deg"][()])
PY
  ;;
dem_calibrate_repose)
  # A synthetic target: the tool's own angle at γ = 0.02 mJ/m², the mean over seeds 7–9 (σ: its
  # standard error); the calibration, from seed 1 (and unseen seeds 2–5 for its scatter), must
  # hold that γ within its 95 % interval.
  cfg=$HELPERS/../dem/repose_box.toml
  for s in 7 8 9; do
    expect_rc 0 "${ls_[@]}" dem repose -c "$cfg" --surface-energy-mj-m2 0.02 --seed $s -o t$s.h5 --json
    cp "$work/out" t$s.json
  done
  read -r theta sigma < <("$PY" -c "
import json, numpy as np
a = [json.load(open('t%d.json' % s))['angle_deg'] for s in (7, 8, 9)]
print(np.mean(a), np.std(a, ddof=1) / np.sqrt(3))")
  expect_rc 0 "${ls_[@]}" dem calibrate-repose -c "$cfg" --target-deg "$theta" --sigma-deg "$sigma" \
    --range 0.005,0.08 --steps 4 --seeds 4 -o cal.json
  out_has "surface energy"
  "$PY" - "$theta" "$sigma" <<'PY' || fail "calibration"
import json, sys
c = json.load(open("cal.json"))
lo, hi = c["interval_95_mj_m2"]
print("target %.2f ± %.2f°: γ = %.4g mJ/m², 95 %% interval %.4g … %.4g, scatter %.2f°" % (
    float(sys.argv[1]), float(sys.argv[2]), c["surface_energy_mj_m2"], lo, hi,
    c["simulation_scatter_deg"]))
assert lo <= 0.02 <= hi, (lo, hi)
assert lo <= c["surface_energy_mj_m2"] <= hi
assert c["interval_68_mj_m2"][0] >= lo and c["interval_68_mj_m2"][1] <= hi
assert len(c["runs"]) == 2 + 4 + 4 and len(c["scatter_angles_deg"]) == 4 and len(c["curve"]) == 6
assert "surface_energy_mj_m2" in c["source"]["config"]
PY
  expect_rc 5 "${ls_[@]}" dem calibrate-repose -c "$cfg" --target-deg 89 --range 0.005,0.01 --steps 1 --seeds 0 -o bad.json
  err_has "widen --range"; no_file bad.json
  ;;
dem_spread_hopper)
  # The hopper scenario: the dose released along the bed, settled, levelled by the roller.
  cfg=$HELPERS/../dem/tiny_hopper.toml
  # The same run stopped while depositing, then while spreading, and resumed, at the same time as
  # the whole run: one thread each (the results are the same for any thread count), in a work
  # directory of its own (expect_rc keeps its output there).
  (
    work=$work/split && mkdir "$work" && cd "$work" || exit 1
    export OMP_NUM_THREADS=1
    expect_rc 7 "${ls_[@]}" dem spread -c "$cfg" -o part.h5 --stop-after-steps 30000
    "$PY" -c "import h5py; p = h5py.File('part.h5.checkpoint.h5')['scenario'].attrs['phase']; assert p in ('deposit', b'deposit'), p" \
      || fail "not stopped while depositing"
    expect_rc 7 "${ls_[@]}" dem spread -c "$cfg" -o part.h5 --resume --stop-after-steps 150000
    "$PY" -c "import h5py; p = h5py.File('part.h5.checkpoint.h5')['scenario'].attrs['phase']; assert p in ('spread', b'spread'), p" \
      || fail "not stopped while spreading"
    expect_rc 0 "${ls_[@]}" dem spread -c "$cfg" -o part.h5 --resume
  ) &
  split=$!
  OMP_NUM_THREADS=1 expect_rc 0 "${ls_[@]}" dem spread -c "$cfg" -o full.h5 --heap deposit.h5
  out_has "2000 initial"; out_has "depositing"
  "$PY" - <<'PY' || fail "hopper run"
import h5py, numpy as np
f = h5py.File("full.h5"); r = f["run"].attrs
# Particles conserved: the dose, all released, all accounted for after the pass.
assert r["scenario"] == "hopper" and r["hopper_released"] == r["particles_initial"] == 2000, dict(r)
assert r["particles_in_bed"] + r["particles_in_heap"] + r["particles_lost"] == 2000, dict(r)
assert f["particles/x"].shape == (2000 - r["particles_lost"],)
# The deposit's volume is the dose's: the deposit map over the whole bed integrates to the
# spheres' volumes (4/3 π r³) between those wholly on it and those touching it.
d = h5py.File("deposit.h5")["particles"]
x, rad = d["x"][()], d["radius"][()]
assert x.shape == (2000,)
lay = f["layers/dem_quick_deposit"]
px = lay.attrs["pixel_size_um"] * 1e-6
v_map = (lay["depth"][()] * 1e-6).sum() * px * px
lo, hi = 0.0, lay["depth"].shape[1] * px
v = 4 / 3 * np.pi * rad**3
inside = v[(x - rad >= lo) & (x + rad <= hi)].sum()
touching = v[(x + rad > lo) & (x - rad < hi)].sum()
assert inside * 0.995 <= v_map <= touching * 1.005, (inside, v_map, touching)
print("deposit volume %.4g mm³ on the bed map; spheres wholly on it %.4g, touching it %.4g"
      % (v_map * 1e9, inside * 1e9, touching * 1e9))
# The roller levels the cohesive deposit: lower variance where the deposit lay.
dep = lay["depth"][()][:, 30:75]
fin = f["layers/dem_quick/depth"][()][:, 30:75]
print("x 0.47-1.16 mm: deposit mean %.2f µm variance %.2f µm², levelled mean %.2f µm variance %.2f µm²"
      % (dep.mean(), dep.var(), fin.mean(), fin.var()))
assert fin.var() < dep.var(), (fin.var(), dep.var())
PY
  # The resumed run is the same run.
  wait "$split" || fail "the stopped and resumed hopper run"
  "$PY" - <<'PY' || fail "resumed hopper run differs"
import h5py, numpy as np
a, b = h5py.File("full.h5"), h5py.File("split/part.h5")
for k in ("layers/dem_quick_deposit/depth", "layers/dem_quick/depth", "particles/x",
          "particles/z", "particles/vx", "roller_forces/force_x_n"):
    assert np.array_equal(a[k][()], b[k][()]), k
PY
  ;;
dem_spread_resume)
  cfg=$HELPERS/../dem/tiny_spread.toml
  # The whole run (with snapshots) and a blade run beside the stopped-and-resumed one: one thread
  # each, their expect_rc output in a directory of their own.
  (
    work=$work/whole && mkdir "$work" || exit 1
    export OMP_NUM_THREADS=1
    expect_rc 0 "${ls_[@]}" dem spread -c "$cfg" -o full.h5 --snapshots-ms 10
    "$PY" - <<'PY' || fail "snapshots"
import h5py, xml.etree.ElementTree as ET
f = h5py.File("full.h5")
snaps = sorted(f["snapshots"].keys())
pvd = ET.parse("full_snapshots/snapshots.pvd").getroot()
entries = pvd.findall(".//DataSet")
assert len(snaps) >= 4 and len(entries) == len(snaps), (len(snaps), len(entries))
times = [float(e.get("timestep")) for e in entries]
assert all(b > a for a, b in zip(times, times[1:])), times
last = ET.parse("full_snapshots/" + entries[-1].get("file")).getroot()
npts = int(last.find(".//Piece").get("NumberOfPoints"))
assert npts == f["snapshots"][snaps[-1]]["x"].shape[0] == f["particles/x"].shape[0], npts
PY
    expect_rc 0 "${ls_[@]}" dem spread -c "$cfg" -o blade.h5 --spreader blade
    "$PY" - <<'PY' || fail "blade run"
import h5py
f = h5py.File("blade.h5"); r = f["run"].attrs
assert r["particles_in_bed"] + r["particles_in_heap"] + r["particles_lost"] == r["particles_initial"]
d = f["layers/dem_quick/depth"][()]
assert d.mean() > 10, d.mean()
assert f["roller_forces"].attrs["spreader"] == "blade"
PY
  ) &
  whole=$!
  expect_rc 7 "${ls_[@]}" dem spread -c "$cfg" -o part.h5 --stop-after-steps 6000
  no_file part.h5; [ -f part.h5.checkpoint.h5 ] || fail "no checkpoint"
  expect_rc 6 "${ls_[@]}" dem spread -c "$cfg" -o part.h5
  err_has "--resume"
  expect_rc 7 "${ls_[@]}" dem spread -c "$cfg" -o part.h5 --resume --stop-after-steps 12000
  err_has "this invocation: 12"
  err_has "particle-steps/s; pairs "
  expect_rc 4 "${ls_[@]}" dem spread -c "$cfg" -o part.h5 --resume --surface-energy-mj-m2 0.5
  err_has "another configuration"
  # The checkpoint's random-number state names the seed of the configuration it stores.
  "$PY" - <<'PY' || fail "checkpoint random-number state"
import h5py
with h5py.File("part.h5.checkpoint.h5", "r") as f:
    txt = lambda v: v.decode() if isinstance(v, bytes) else v
    rng, cfg = txt(f["scenario"].attrs["rng"]), txt(f.attrs["config"])
    seed = int(cfg.split("seed = ", 1)[1].split()[0])
    assert f"radii seeded with {seed}, lattice jitter with {seed ^ 0x9e3779b97f4a7c15} " in rng, rng
    assert "none while stepping" in rng, rng
PY
  # Damaged copies: a short particle array, a pair naming a particle that is not there, a pair
  # listed twice, a split beyond the pair list.
  cp part.h5.checkpoint.h5 short.h5.checkpoint.h5
  cp part.h5.checkpoint.h5 badpair.h5.checkpoint.h5
  cp part.h5.checkpoint.h5 duppair.h5.checkpoint.h5
  cp part.h5.checkpoint.h5 badsplit.h5.checkpoint.h5
  cp part.h5.checkpoint.h5 nokey.h5.checkpoint.h5
  "$PY" - <<'PY' || fail "damaging the checkpoints"
import h5py
with h5py.File("short.h5.checkpoint.h5", "r+") as f:
    y = f["particles/y"][()]
    del f["particles/y"]
    f["particles/y"] = y[:-1]
with h5py.File("badpair.h5.checkpoint.h5", "r+") as f:
    ij = f["pairs/ij"]
    ij[0, 1] = f["particles/x"].shape[0] + 5
with h5py.File("duppair.h5.checkpoint.h5", "r+") as f:
    ij = f["pairs/ij"]
    assert ij.shape[0] > 3
    ij[3] = ij[1]
with h5py.File("badsplit.h5.checkpoint.h5", "r+") as f:
    f["pairs/chunk_split"][0] = f["pairs/ij"].shape[0] + 100
with h5py.File("nokey.h5.checkpoint.h5", "r+") as f:
    del f["scenario"].attrs["lost"]
PY
  expect_rc 3 "${ls_[@]}" dem spread -c "$cfg" -o short.h5 --resume
  err_has "short.h5.checkpoint.h5"; err_has "dataset 'y'"; no_file short.h5
  expect_rc 3 "${ls_[@]}" dem spread -c "$cfg" -o badpair.h5 --resume
  err_has "badpair.h5.checkpoint.h5"; err_has "checkpoint pair 0 joins"; no_file badpair.h5
  expect_rc 3 "${ls_[@]}" dem spread -c "$cfg" -o duppair.h5 --resume
  err_has "duppair.h5.checkpoint.h5"; err_has "checkpoint pair 3 joins"; err_has "as pair 1 does"
  no_file duppair.h5
  expect_rc 3 "${ls_[@]}" dem spread -c "$cfg" -o badsplit.h5 --resume
  err_has "badsplit.h5.checkpoint.h5"; err_has "chunk_split[0]"; no_file badsplit.h5
  expect_rc 3 "${ls_[@]}" dem spread -c "$cfg" -o nokey.h5 --resume
  err_has "nokey.h5.checkpoint.h5"; err_has "no attribute 'lost'"; no_file nokey.h5
  OMP_NUM_THREADS=1 expect_rc 0 "${ls_[@]}" dem spread -c "$cfg" -o part.h5 --resume
  no_file part.h5.checkpoint.h5
  wait "$whole" || fail "the whole run or the blade run"
  "$PY" - <<'PY' || fail "resumed run differs"
import h5py, numpy as np
a, b = h5py.File("full.h5"), h5py.File("part.h5")
for k in ("layers/dem_quick/depth", "particles/x", "particles/z", "particles/vx",
          "roller_forces/force_x_n", "roller_forces/torque_y_n_m"):
    assert np.array_equal(a[k][()], b[k][()]), k
PY
  ;;
*)
  fail "unknown case $case_name" ;;
esac
echo "ok: $case_name"
