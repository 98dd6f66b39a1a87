#!/usr/bin/python3
"""Check a `layerscope report` of the fixture study (fixtures/studies/ti64_set.toml) against
numpy computed from the fixture layers themselves: the summary table, the CDF band, the sweep, the washboard table, the map and uncertainty CSVs,
and
that every figure is a well-formed PNG/SVG/PDF of the documented size, linked from index.html."""
import json
import struct
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np

out, fixture = Path(sys.argv[1]), sys.argv[2]


def table(name):
    rows = [l for l in open(out / name, encoding="utf-8") if not l.startswith("#")]
    return np.genfromtxt(rows, delimiter=",", names=True, dtype=None, encoding="utf-8")


layers = {}
with h5py.File(fixture) as f:
    for name in ("layer_1", "layer_2", "layer_3"):
        d = f[f"layers/{name}/depth"][()].astype(np.float64)
        d[f[f"layers/{name}/valid"][()] == 0] = np.nan  # invalid pixels count nowhere
        layers[name] = d

# Summary: population mean and variance, skewness g1, per layer.
s = table("summary.csv")
for i, name in enumerate(("layer_1", "layer_2", "layer_3")):
    d = layers[name][np.isfinite(layers[name])]
    assert s["map"][i] == f"layer {i + 1}", s["map"][i]
    assert abs(s["mean_um"][i] - d.mean()) < 1e-9 * d.mean(), (name, s["mean_um"][i], d.mean())
    assert abs(s["variance_um2"][i] - d.var()) < 1e-9 * d.var()
    g1 = ((d - d.mean()) ** 3).mean() / d.var() ** 1.5
    assert abs(s["skewness_g1"][i] - g1) < 1e-9, (s["skewness_g1"][i], g1)

# CDF band: each layer's empirical CDF on the grid, mean ± 3 sample sd (ddof 1), clipped.
c = table("cdf_ti64.csv")
t = c["x"][c["series"] == "layer 1"]
cdfs = np.array([[np.count_nonzero(layers[n] <= v) / np.isfinite(layers[n]).sum() for v in t]
                 for n in ("layer_1", "layer_2", "layer_3")])
for k, n in enumerate(("layer 1", "layer 2", "layer 3")):
    assert np.allclose(c["y"][c["series"] == n], cdfs[k], rtol=0, atol=1e-12), n
band = c[c["series"] == "mean ± 3σ"]
mu, sd = cdfs.mean(0), cdfs.std(0, ddof=1)
assert np.allclose(band["y"], mu, atol=1e-12)
assert np.allclose(band["lower"], np.clip(mu - 3 * sd, 0, 1), atol=1e-12)
assert np.allclose(band["upper"], np.clip(mu + 3 * sd, 0, 1), atol=1e-12)

# Sweep over the layer index: one layer per value, so y is that layer's mean and the error 0.
w = table("sweep_mean_um.csv")
assert np.allclose(w["x"], [1, 2, 3])
assert np.allclose(w["y"], [np.nanmean(layers[n]) for n in ("layer_1", "layer_2", "layer_3")],
                   rtol=1e-12)
assert (w["error"] == 0).all()

# Washboard (the fixture's 50 mm/s, 250 rpm, 15 um TIR, nominal 100 um): f0 = (rpm/60)/v, the
# predicted variance (phi TIR/2)^2/2, and the found variance as numpy's FFT power summed over the
# spreading wedge (+-15 deg) within the band, for the all-valid layers.
wb = table("washboard.csv")
for i, name in enumerate(("layer_1", "layer_2", "layer_3")):
    phi = np.nanmean(layers[name]) / 100.0
    assert abs(wb["f0_per_mm"][i] - 250 / 60 / 50) < 1e-12 and abs(wb["period_mm"][i] - 12) < 1e-12
    assert abs(wb["predicted_variance_um2"][i] - (phi * 7.5) ** 2 / 2) < 1e-9
    if name == "layer_3":
        continue  # masked corner: the PSD analyses the largest all-valid rectangle
    d = layers[name] - layers[name].mean()
    p = np.abs(np.fft.fft2(d)) ** 2 / d.size ** 2
    fy, fx = np.meshgrid(np.fft.fftfreq(d.shape[0], 0.0155), np.fft.fftfreq(d.shape[1], 0.0155),
                         indexing="ij")
    f = np.hypot(fx, fy)
    cells = ((f >= wb["band_lo_per_mm"][i]) & (f <= wb["band_hi_per_mm"][i]) &
             (np.abs(fy) <= np.tan(np.radians(15)) * np.abs(fx)))
    assert abs(wb["band_variance_um2"][i] - p[cells].sum()) < 1e-9 * p[cells].sum(), (
        name, wb["band_variance_um2"][i], p[cells].sum())

# Map CSV: exactly the map, with pixel centres in mm.
lines = [l for l in open(out / "map_layer_3.csv", encoding="utf-8") if not l.startswith("#")]
m = np.genfromtxt(lines[1:], delimiter=",")
assert m.shape == (128, 801), m.shape
assert np.allclose(m[:, 0], (np.arange(128) + 0.5) * 0.0155)
assert np.array_equal(m[:, 1:], layers["layer_3"], equal_nan=True)

# Uncertainty map CSV: the layer's 1-sigma uncertainty dataset.
lines = [l for l in open(out / "unc_layer_1.csv", encoding="utf-8") if not l.startswith("#")]
u = np.genfromtxt(lines[1:], delimiter=",")
with h5py.File(fixture) as f:
    assert np.array_equal(u[:, 1:], f["layers/layer_1/uncertainty"][()].astype(np.float64))

# Figures: well formed, the map PNG the documented size (900 px box in the map's aspect).
index = (out / "index.html").read_text(encoding="utf-8")
figs = sorted(p for p in out.iterdir() if p.suffix in (".png", ".svg", ".pdf"))
assert len(figs) == 39, len(figs)  # (3 layers x (map, uncertainty, PSD) + CDF + 3 sweeps) x 3
for p in figs:
    b = p.read_bytes()
    assert p.name in index, p.name
    assert (out / (p.stem + ".csv")).is_file(), p.stem
    if p.suffix == ".png":
        assert b[:8] == b"\x89PNG\r\n\x1a\n", p
        wpx, hpx = struct.unpack(">II", b[16:24])
        if p.name.startswith("map_"):
            assert (wpx, hpx) == (1160, 144 + 170), (p.name, wpx, hpx)
    elif p.suffix == ".svg":
        assert ET.fromstring(b).tag == "{http://www.w3.org/2000/svg}svg", p
    else:
        assert b[:5] == b"%PDF-" and b.rstrip().endswith(b"%%EOF"), p

prov = json.loads((out / "provenance.json").read_text())
assert prov["layerscope"]["version"] and prov["manifest"]["sweep"]["parameter"] == "layer_index"
assert all(i["input_sha256"].startswith("sha256:") for i in prov["inputs"])
print("ok")
