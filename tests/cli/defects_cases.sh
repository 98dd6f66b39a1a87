#!/usr/bin/env bash
# `layerscope defects` and `dem render` cases, one per CTest test: bash defects_cases.sh CASE
# (environment: lib.sh).
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

# make_map OUT: a rough layer (N(50, 4) um, 240 x 640 px at 10 um) written by h5py in layerscope's
# layout, with two bare disks, two streaks along x (2.0 and 3.5 mm long), two clumps (+60 um) and
# an invalid column through one bare disk (so it is two patches).
make_map() {
  "$PY" - "$1" <<'PY' || fail "make_map"
import h5py, numpy as np, sys
rng = np.random.default_rng(11)
t = rng.normal(50.0, 4.0, size=(240, 640))
yy, xx = np.mgrid[0:240, 0:640]
t[np.hypot(xx - 100, yy - 60) <= 15] = 0.0
t[np.hypot(xx - 580, yy - 200) <= 25] = 0.0
t[40:52, 200:400] = rng.normal(6.0, 2.0, size=(12, 200)).clip(0.5)
t[150:160, 150:500] = rng.normal(10.0, 2.0, size=(10, 350)).clip(0.5)
t[100:114, 560:574] += 60.0
t[200:215, 300:312] += 60.0
valid = np.ones(t.shape, np.uint8)
valid[30:90, 100] = 0
with h5py.File(sys.argv[1], "w") as f:
    f.attrs["format"] = "layerscope-layers/1"
    g = f.create_group("layers/synthetic")
    g.attrs["pixel_size_um"] = 10.0
    g.attrs["source"] = "dem"
    g["depth"] = t.astype(np.float32)
    g["valid"] = valid
PY
}

case $case_name in
defects_matches_scipy)
  # Bare patches and clumps against scipy.ndimage.label (8-connected) on the same masks; the
  # streaks against their construction.
  make_map m.h5
  expect_rc 0 "${ls_[@]}" defects m.h5 --json -o d.json
  expect_rc 0 "${ls_[@]}" defects m.h5 -o d.csv
  "$PY" - <<'PY' || fail "defects against scipy"
import csv, h5py, json, numpy as np
from scipy import ndimage
g = h5py.File("m.h5")["layers/synthetic"]
t = g["depth"][()].astype(np.float64); ok = g["valid"][()] == 1
p = 0.010  # mm
d = json.load(open("d.json"))
L = d["layers"][0]
assert d["config"]["defects"]["streak_depth_fraction"] == 0.5
eight = np.ones((3, 3), int)
def areas(mask, min_mm2=0.0):
    lab, n = ndimage.label(mask, structure=eight)
    a = np.bincount(lab.ravel())[1:] * p * p
    return np.sort(a[a >= min_mm2])
comp = L["components"]
bare = areas(ok & (t <= 0))
got = np.sort([c["area_mm2"] for c in comp if c["kind"] == "bare_patch"])
assert L["bare_patches"]["count"] == len(bare) == 3, (L["bare_patches"]["count"], len(bare))
assert np.allclose(got, bare, rtol=1e-12), (got, bare)
assert abs(L["bare_patches"]["area_fraction"] - bare.sum() / (ok.sum() * p * p)) < 1e-12
v = t[ok]
thr = v.mean() + 3 * v.std()
assert abs(L["clumps"]["threshold_um"] - thr) < 1e-6 * thr, (L["clumps"]["threshold_um"], thr)
clumps = areas(ok & (t > thr), 0.01)
got = np.sort([c["area_mm2"] for c in comp if c["kind"] == "clump"])
assert len(clumps) == 2 and np.allclose(got, clumps, rtol=1e-12), (got, clumps)
st = sorted((c for c in comp if c["kind"] == "streak"), key=lambda c: c["length_mm"])
assert len(st) == 2, st
for c, (length, width, depth) in zip(st, [(200, 12, 6.0), (350, 10, 10.0)]):
    assert abs(c["length_mm"] - length * p) <= p, c
    assert abs(c["mean_width_mm"] - width * p) <= 0.05 * width * p, c
    deficit = (np.median(v) - depth) * width * p
    assert abs(c["deficit_um_mm"] - deficit) <= 0.05 * deficit, (c, deficit)
rows = list(csv.DictReader(l for l in open("d.csv") if not l.startswith("#")))
assert len(rows) == 1 and int(rows[0]["streak_count"]) == 2 and int(rows[0]["bare_count"]) == 3
assert abs(float(rows[0]["streak_count_per_cm2"]) - 2 / (ok.sum() * p * p / 100)) < 1e-9
PY
  ;;
defects_overlay)
  make_map m.h5
  expect_rc 0 "${ls_[@]}" defects m.h5 --overlay ov --formats png,svg -o d.csv
  err_has "overlays of 1 map"
  [ -s ov/m.h5_synthetic_defects.png ] && [ -s ov/m.h5_synthetic_defects.svg ] || fail "overlay figures"
  "$PY" - <<'PY' || fail "overlay components"
import csv, struct
rows = list(csv.DictReader(l for l in open("ov/m.h5_synthetic_defects_components.csv") if not l.startswith("#")))
kinds = sorted(r["kind"] for r in rows)
assert kinds == ["bare_patch"] * 3 + ["clump"] * 2 + ["streak"] * 2, kinds
png = open("ov/m.h5_synthetic_defects.png", "rb").read(24)
w, h = struct.unpack(">II", png[16:24])
assert w > h > 0, (w, h)
PY
  expect_rc 6 "${ls_[@]}" defects m.h5 --overlay ov -o d2.csv
  err_has "ov"; no_file d2.csv
  expect_rc 0 "${ls_[@]}" defects "$tif" --pixel-size-um 15.5 ;;
defects_bad_input)
  make_map m.h5
  expect_rc 4 "${ls_[@]}" defects m.h5 --streak-depth-fraction 1.5 -o d.csv
  err_has "--streak-depth-fraction"; no_file d.csv
  expect_rc 4 "${ls_[@]}" defects m.h5 --clump-k-sd -2 --overlay ov
  err_has "--clump-k-sd"; no_file ov
  expect_rc 4 "${ls_[@]}" defects m.h5 --streak-min-aspect 0.5
  err_has "--streak-min-aspect"
  expect_rc 3 "${ls_[@]}" defects missing.h5
  err_has "missing.h5"
  only_entries 1 ;;
render_discs)
  # A hand-written dump (SI): four particles in the window 0..2 x 0..1 mm, two outside it. The
  # smallest and the largest radius must appear at their centres' pixels in viridis's end colours
  # (#440154, #fde725, the published table), the page laid out as figure.hpp states: a 2 x 1 mm
  # window gives a 900 x 450 box, 90 from the left and 80 from the bottom of a 1160 x 620 page.
  cat > d.dump <<'DUMP'
ITEM: TIMESTEP
100
ITEM: NUMBER OF ATOMS
6
ITEM: BOX BOUNDS pp pp ff
0 0.003
0 0.001
0 0.001
ITEM: ATOMS id x y z radius vx vy vz
1 0.0005 0.0005 0.00002 0.00002 0 0 0
2 0.0015 0.0002 0.00003 0.00006 0.01 0 0
3 0.0010 0.0008 0.00002 0.00004 0 0 0
4 0.0018 0.0007 0.00002 0.00003 0 0 0
5 0.0025 0.0005 0.00002 0.00002 0 0 0
6 0.0021 0.0005 0.00002 0.00002 0 0 0
DUMP
  expect_rc 0 "${ls_[@]}" dem render d.dump --units si --window-mm 0,2,0,1 --colour radius -o top.png
  out_has "4 particles drawn"
  "$PY" - "$HELPERS" <<'PY' || fail "render pixels"
import csv, sys
sys.path.insert(0, sys.argv[1])
import png_pixels
rows = list(csv.reader(l for l in open("top.csv") if not l.startswith("#")))[1:]
assert len(rows) == 4, rows
png = png_pixels.read_png("top.png")
assert (png[0], png[1]) == (1160, 620), png[:2]
def at(u, v):
    return png_pixels.pixel(png, round(90 + u / 2 * 900), round(620 - 80 - v / 1 * 450))
def near(c, hexcol):
    want = tuple(int(hexcol[i:i + 2], 16) for i in (1, 3, 5))
    assert all(abs(a - b) <= 3 for a, b in zip(c, want)), (c, hexcol)
near(at(0.5, 0.5), "#440154")   # radius 20 um, the smallest drawn
near(at(1.5, 0.2), "#fde725")   # radius 60 um, the largest
assert at(0.25, 0.9) == (255, 255, 255), at(0.25, 0.9)  # no particle there
PY
  expect_rc 0 "${ls_[@]}" dem render d.dump --units si --colour speed --view side -o side.svg
  [ -s side.svg ] && [ -s side.csv ] || fail "side view files"
  expect_rc 6 "${ls_[@]}" dem render d.dump --units si -o top.png
  err_has "--force"
  expect_rc 4 "${ls_[@]}" dem render d.dump --units si --window-mm 1,1,0,1 -o empty.png
  err_has "--window-mm"; no_file empty.png; no_file empty.csv
  expect_rc 4 "${ls_[@]}" dem render d.dump --units si --view front -o v.png
  err_has "--view"
  expect_rc 4 "${ls_[@]}" dem render d.dump --units si --time-ms 3 -o t.png
  err_has "--timestep"
  sed 's/ radius vx vy vz$/ radius/; s/ 0 0 0$//; s/ 0.01 0 0$//' d.dump > nov.dump
  expect_rc 4 "${ls_[@]}" dem render nov.dump --units si --colour speed -o s.png
  err_has "velocities" ;;
render_spread_report)
  # A spread output with snapshots: the side view at 20 ms draws the particles whose centres are
  # in its window (counted here from the snapshot with h5py) and the roller at its place then;
  # the report of a manifest with [defects] and [[renders]] holds their tables and figures.
  cfg=$HELPERS/../dem/tiny_spread.toml
  expect_rc 0 "${ls_[@]}" dem spread -c "$cfg" -o s.h5 --snapshots-ms 10
  expect_rc 0 "${ls_[@]}" dem render s.h5 --view side --time-ms 20 --window-mm -0.2,1.2,0,0.3 -o side.png
  "$PY" - <<'PY' || fail "side view of a snapshot"
import csv, h5py, numpy as np
f = h5py.File("s.h5")
snap = min(f["snapshots"].values(), key=lambda g: abs(g.attrs["time_s"] - 0.020))
x, z = snap["x"][()] * 1e3, snap["z"][()] * 1e3
inside = ((x >= -0.2) & (x < 1.2) & (z >= 0) & (z < 0.3)).sum()
rows = list(csv.reader(l for l in open("side.csv") if not l.startswith("#")))[1:]
assert len(rows) == inside, (len(rows), inside)
a = f["roller_forces"].attrs
t = snap.attrs["time_s"]
cx = a["roller_centre_x0_m"] + a["roller_traverse_m_s"] * min(t, (a["roller_stop_x_m"] - a["roller_centre_x0_m"]) / a["roller_traverse_m_s"])
note = [l for l in open("side.csv") if l.startswith("# roller:")][0]
got = float(note.split("centre x ")[1].split(" mm")[0])
assert abs(got - cx * 1e3) < 1e-9, (got, cx * 1e3)
PY
  expect_rc 4 "${ls_[@]}" dem render s.h5 --time-ms 25 -o late.png
  err_has "--time-ms 25"; err_has "10.04"; no_file late.png
  cat > study.toml <<'TOML'
[study]
title = "defects and renders"
formats = ["png"]
[[layers]]
file = "s.h5"
[defects]
streak_depth_fraction = 0.4
[[renders]]
file = "s.h5"
view = "top"
[[renders]]
file = "s.h5"
view = "side"
time_ms = 20
label = "heap_20ms"
TOML
  expect_rc 0 "${ls_[@]}" report study.toml -o rep
  for f in defects.csv defects_dem_quick.png defects_dem_quick_components.csv render_s_top.png \
           render_s_top.csv render_heap_20ms.png render_heap_20ms.csv; do
    [ -s "rep/$f" ] || fail "report lacks $f"
  done
  grep -q 'id="defects"' rep/index.html && grep -q 'id="renders"' rep/index.html || fail "index sections"
  "$PY" -c "import json; m = json.load(open('rep/provenance.json'))['manifest']; assert m['defects']['streak_depth_fraction'] == 0.4 and len(m['renders']) == 2, m" \
    || fail "provenance of the sections"
  printf '[[layers]]\nfile = "s.h5"\n[defects]\nclump_k_sd = -1\n' > bad.toml
  expect_rc 4 "${ls_[@]}" report bad.toml -o rep2
  err_has "defects.clump_k_sd"; no_file rep2
  printf '[[layers]]\nfile = "s.h5"\n[[renders]]\nfile = "s.h5"\ncolour = "mass"\n' > bad2.toml
  expect_rc 4 "${ls_[@]}" report bad2.toml -o rep2
  err_has "renders[0]"; err_has "--colour"; no_file rep2 ;;
*) fail "unknown case $case_name" ;;
esac
