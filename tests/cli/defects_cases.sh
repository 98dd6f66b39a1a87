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
*) fail "unknown case $case_name" ;;
esac
