#!/usr/bin/python3
"""Compare `layerscope metrics --json` with the numpy/scipy reference values of the fixtures."""
import json
import sys

out = json.load(open(sys.argv[1]))
ref = json.load(open(sys.argv[2]))
assert out["layerscope"]["version"], "version missing"
layers = {l["map"].rsplit(":", 1)[-1]: l for l in out["layers"]}
tif = [l for l in out["layers"] if l["map"].endswith(".tif")][0]
for name, r in ref["layers"].items():
    got = layers[name]
    for key in ("mean_um", "variance_um2", "sample_variance_um2", "skewness_g1", "skewness_G1",
                "min_um", "max_um", "coverage", "coverage_threshold_um", "packing_fraction"):
        tol = 1e-9 * max(1.0, abs(r[key]))
        assert abs(got[key] - r[key]) <= tol, (name, key, got[key], r[key])
    for p, v in zip(r["percentiles"], r["percentiles_um"]):
        assert abs(got["percentiles_um"][f"p{p}"] - v) <= 1e-9, (name, p)
# The TIFF is layer_1 without uncertainty or metadata: same moments, coverage threshold 0.
r = ref["layers"]["layer_1"]
assert abs(tif["skewness_g1"] - r["skewness_g1"]) < 1e-9
assert tif["coverage_threshold_um"] == 0 and tif["packing_fraction"] is None
print("ok")
