#!/usr/bin/env bash
# `layerscope compare` cases, one per CTest test: bash compare_cases.sh CASE (environment: lib.sh).
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

# make_sim OUT: five "simulated" layers written by h5py in layerscope's layout (so the reader is
# not its own oracle): gamma-distributed depths of means 40..60 um, sweep attribute
# sweep_material.surface_energy_mj_m2 = 0.02 * 2^i, 64 x 200 px at 15.5 um.
make_sim() {
  "$PY" - "$1" <<'PY' || fail "make_sim"
import h5py, numpy as np, sys
rng = np.random.default_rng(5)
with h5py.File(sys.argv[1], "w") as f:
    f.attrs["format"] = "layerscope-layers/1"
    for i, m in enumerate([60, 55, 50, 45, 40]):
        g = f.create_group(f"layers/m{i:03d}")
        g.attrs["pixel_size_um"] = 15.5
        g.attrs["source"] = "dem"
        g.attrs["sweep_material.surface_energy_mj_m2"] = 0.02 * 2**i
        g.attrs["sweep_material.preset"] = "Ti-6Al-4V"
        g["depth"] = rng.gamma(6.0, m / 6.0, size=(64, 200)).astype(np.float32)
PY
}

case $case_name in
compare_matches_scipy)
  # W1 and KS against scipy.stats on the pooled experimental pixels (the mean of equal-sized
  # layers' CDFs is the pooled CDF), moments against numpy; noise-aware is off.
  make_sim sim.h5
  expect_rc 0 "${ls_[@]}" compare -e "$set_" -s sim.h5 --noise off --bootstrap 20 -o cmp --formats png
  out_has "best by w1_um"; out_has "surface_energy_mj_m2"
  "$PY" - "$set_" <<'PY' || fail "compare.csv against scipy"
import csv, h5py, json, numpy as np, sys
from scipy import stats
e = h5py.File(sys.argv[1])["layers"]
pooled = np.concatenate([e[k]["depth"][()][e[k]["valid"][()] == 1] for k in e]).astype(np.float64)
means = [e[k]["depth"][()][e[k]["valid"][()] == 1].astype(np.float64).mean() for k in e]
s = h5py.File("sim.h5")["layers"]
rows = list(csv.DictReader(l for l in open("cmp/compare.csv") if not l.startswith("#")))
best = json.load(open("cmp/best_match.json"))
step = best["grid"]["step_um"]
assert best["noise"]["model"] == "off"
assert len(rows) == 5
for r in rows:
    d = s[r["layer"]]["depth"][()].astype(np.float64).ravel()
    w1 = stats.wasserstein_distance(d, pooled)
    ks = stats.ks_2samp(d, pooled).statistic
    assert abs(float(r["w1_um"]) - w1) <= step, (r["layer"], r["w1_um"], w1, step)
    assert abs(float(r["ks"]) - ks) <= 0.01, (r["layer"], r["ks"], ks)
    assert abs(float(r["d_mean_um"]) - (d.mean() - np.mean(means))) < 1e-6
    assert abs(float(r["d_mean_sd"]) - (d.mean() - np.mean(means)) / np.std(means, ddof=1)) < 1e-6
    assert abs(float(r["d_skewness_g1"]) - (stats.skew(d) - np.mean([stats.skew(e[k]["depth"][()][e[k]["valid"][()] == 1].astype(np.float64)) for k in e]))) < 1e-6
    assert r["w1_um_noise_aware"] == ""
# The experiment's mean is about 52 um: the 50 um member (index 2) is closest by W1.
w = {b["distance"]: b for b in best["best"]}
assert w["w1_um"]["member"] == "m002" and not w["w1_um"]["at_edge"], w["w1_um"]
lo, hi = w["w1_um"]["interval_16_84"]
assert lo <= w["w1_um"]["interpolated"] <= hi or w["w1_um"]["resamples_at_edge"] > 0, w["w1_um"]
assert w["w1_um"]["resamples"] == 20
PY
  for f in compare_cdf compare_w1_um compare_ks compare_band_exit compare_psd_log_rms compare_variance_mean; do
    [ -s "cmp/$f.png" ] && [ -s "cmp/$f.csv" ] || fail "figure $f"
  done
  ;;
compare_bad_input)
  make_sim sim.h5
  # A parameter a simulated layer lacks: the h5py file without sweep attributes on one layer.
  "$PY" - <<'PY' || fail "setup"
import h5py, shutil
shutil.copy("sim.h5", "lacks.h5")
with h5py.File("lacks.h5", "a") as f:
    del f["layers/m003"].attrs["sweep_material.surface_energy_mj_m2"]
with h5py.File("empty.h5", "w") as f:
    f.attrs["format"] = "layerscope-layers/1"
    f.create_group("layers")
PY
  expect_rc 3 "${ls_[@]}" compare -e "$set_" -s lacks.h5 -p surface_energy_mj_m2 -o res
  err_has "simulated layer m003 has no parameter 'surface_energy_mj_m2'"; no_file res
  expect_rc 3 "${ls_[@]}" compare -e empty.h5 -s sim.h5 -o res
  err_has "empty.h5"; no_file res
  # Mixed shapes inside the experimental set: a set layer and a simulated one.
  expect_rc 3 "${ls_[@]}" compare -e "$set_:layer_1" sim.h5:m000 -s sim.h5 -o res
  err_has "mixes shapes"; err_has "m000"; no_file res
  # A TIFF at 10 um against 15.5 um maps: a ratio of 1.55 is refused with the numbers.
  expect_rc 3 "${ls_[@]}" compare -e "$tif" --pixel-size-um 10 -s sim.h5 -o res
  err_has "pixel size 10 µm does not divide the common pixel size 15.5 µm"; no_file res
  expect_rc 2 "${ls_[@]}" compare -e "$set_" -s sim.h5 --noise loud -o res
  no_file res
  expect_rc 0 "${ls_[@]}" compare -e "$set_" -s sim.h5 --bootstrap 0 -o res
  expect_rc 6 "${ls_[@]}" compare -e "$set_" -s sim.h5 --bootstrap 0 -o res
  err_has "exists"
  ;;
compare_block_average)
  # A 31 um simulation against the 15.5 um experiment: the experiment is block-averaged 2 x 2,
  # and its mean is kept (numpy's reshape-mean as the reference).
  "$PY" - "$set_" <<'PY' || fail "setup"
import h5py, numpy as np, sys
rng = np.random.default_rng(2)
with h5py.File("coarse.h5", "w") as f:
    f.attrs["format"] = "layerscope-layers/1"
    g = f.create_group("layers/c")
    g.attrs["pixel_size_um"] = 31.0
    g["depth"] = rng.normal(50, 10, size=(40, 100)).astype(np.float32)
PY
  expect_rc 0 "${ls_[@]}" compare -e "$set_:layer_1" "$set_:layer_2" -s coarse.h5 --bootstrap 0 -o cmp --formats png
  "$PY" - "$set_" <<'PY' || fail "block average"
import h5py, json, numpy as np, sys
b = json.load(open("cmp/best_match.json"))
assert b["pixel_size_um"] == 31.0 and b["experiment"]["block_factors"] == [2, 2], b["experiment"]
e = h5py.File(sys.argv[1])["layers"]
m = []
for k in ["layer_1", "layer_2"]:
    d = e[k]["depth"][()].astype(np.float64)
    v = e[k]["valid"][()]
    blocks = d.reshape(64, 2, 400, 2).mean(axis=(1, 3))
    ok = v.reshape(64, 2, 400, 2).min(axis=(1, 3)) == 1
    m.append(blocks[ok].mean())
assert abs(b["experiment"]["mean_um"] - np.mean(m)) < 1e-6, (b["experiment"]["mean_um"], np.mean(m))
PY
  ;;
compare_study_manifest)
  # The [compare] section of a study manifest gives the same compare.csv as the command.
  make_sim sim.h5
  cat >study.toml <<EOF
[study]
title = "compare"
formats = ["png"]
maps = false
[[layers]]
file = "$set_"
group = "experiment"
EOF
  for i in 0 1 2 3 4; do
    printf '[[layers]]\nfile = "sim.h5"\nlayer = "m00%s"\ngroup = "sim"\nparams = { surface_energy_mj_m2 = %s }\n' \
      "$i" "$("$PY" -c "print(0.02 * 2**$i)")" >>study.toml
  done
  printf '[compare]\nexperiment = ["experiment"]\nsimulation = ["sim"]\nparameter = "surface_energy_mj_m2"\nbootstrap = 10\n' >>study.toml
  expect_rc 0 "${ls_[@]}" report study.toml -o rep
  expect_rc 0 "${ls_[@]}" compare -e "$set_" -s sim.h5 -o cmp --bootstrap 10 --formats png
  diff <(grep -v '^#' rep/compare.csv) <(grep -v '^#' cmp/compare.csv) || fail "compare.csv differs"
  grep -q compare_cdf.png rep/index.html || fail "index lacks the comparison"
  printf '[compare]\nexperiment = ["experiment"]\nsimulation = ["nope"]\n' >bad.toml
  sed -n '1,/^\[compare\]/p' study.toml | sed '$d' >bad_study.toml
  cat bad.toml >>bad_study.toml
  expect_rc 4 "${ls_[@]}" report bad_study.toml -o rep2
  err_has "compare.simulation"; err_has "'nope'"; no_file rep2
  ;;
compare_self_identification)
  # Three "experimental" layers made from one member of a 3-member quick sweep (X-ray simulated
  # with the shipped Ti-6Al-4V configuration, Poisson and read noise, and inverted): compare
  # against the whole sweep must pick that member by every noise-aware CDF distance, with an
  # interval that contains it; made from the smallest member, it must say "at the edge".
  printf 'base_preset = "quick"\n[axes]\n"material.surface_energy_mj_m2" = [0.02, 0.32, 2.56]\n' >sweep.toml
  expect_rc 0 "${ls_[@]}" sweep plan sweep.toml -o sw
  expect_rc 0 "${ls_[@]}" sweep run sw --threads 2
  expect_rc 0 "${ls_[@]}" sweep collect sw -o res
  member() { "$PY" -c "import json; print(json.load(open('sw/sweep.json'))['members'][$1]['id'])"; }
  for truth in 1 0; do
    id=$(member $truth)
    exps=()
    for seed in 1 2 3; do
      mkdir -p "st$truth$seed"
      expect_rc 0 "${ls_[@]}" xray simulate -c "$FIXTURES/xray/ti64.toml" --truth "res/layers.h5:$id" \
        -o "st$truth$seed" --seed "$seed"
      expect_rc 0 "${ls_[@]}" xray invert -c "$FIXTURES/xray/ti64.toml" --dark "st$truth$seed/dark.tif" \
        --baseline "st$truth$seed/baseline.tif" --sample "st$truth$seed/sample.tif" \
        -o "exp$truth$seed.h5" --name "exp$seed"
      exps+=("exp$truth$seed.h5")
    done
    expect_rc 0 "${ls_[@]}" compare -e "${exps[@]}" -s res/layers.h5 --block-px 4 -o "cmp$truth" --formats png
    cp "$work/out" "cmp$truth.txt"
  done
  "$PY" - "$(member 1)" "$(member 0)" <<'PY' || fail "self-identification"
import json, sys
truth, smallest = sys.argv[1], sys.argv[2]
b = {x["distance"]: x for x in json.load(open("cmp1/best_match.json"))["best"]}
assert json.load(open("cmp1/best_match.json"))["noise"]["model"] == "sigma-distribution"
for d in ["w1_um_noise_aware", "ks_noise_aware", "band_exit_noise_aware"]:
    assert b[d]["member"] == truth and not b[d]["at_edge"], (d, b[d])
    lo, hi = b[d]["member_interval_16_84"]
    assert lo <= 0.32 <= hi, (d, lo, hi)
    print(f"noise-aware {d}: interpolated {b[d]['interpolated']}, interval {b[d]['interval_16_84']}",
          file=sys.stderr)
# Without the noise-aware blur: printed for the record (the doc states what happens).
for d in ["w1_um", "ks", "band_exit"]:
    print(f"raw {d}: member {b[d]['member']}, interpolated {b[d]['interpolated']}, "
          f"interval {b[d]['interval_16_84']}", file=sys.stderr)
e = {x["distance"]: x for x in json.load(open("cmp0/best_match.json"))["best"]}
for d in ["w1_um_noise_aware", "ks_noise_aware"]:
    assert e[d]["member"] == smallest and e[d]["at_edge"], (d, e[d])
    assert e[d]["verdict"] == "at the edge of the sweep" and e[d]["interpolated"] is None
PY
  grep -q "at the edge of the sweep" cmp0.txt || fail "stdout of the edge case lacks the verdict"
  ;;
*)
  fail "unknown case $case_name"
  ;;
esac
