#!/usr/bin/python3
"""Recompute the radial and wedge band variances of one fixture layer with numpy and compare
with `layerscope psd` CSV output (an independent implementation of docs/physics.md D)."""
import csv
import sys

import h5py
import numpy as np

rows = [r for r in csv.DictReader(l for l in open(sys.argv[1]) if not l.startswith("#"))]
g = h5py.File(sys.argv[2])["layers"][sys.argv[3]]
t = g["depth"][...].astype(np.float64)
p = g.attrs["pixel_size_um"] * 1e-3
u = t - t.mean()
P = np.abs(np.fft.fft2(u)) ** 2 / u.size ** 2
# Signed index × (1/L), as docs/physics.md D.2 writes it; cells that sit on a bin edge to within
# rounding are assigned the same way only if |f| is rounded the same way, so use the same formula.
ny, nx = u.shape
ky = np.rint(np.fft.fftfreq(ny) * ny)[:, None] * (1.0 / (ny * p)) * np.ones((1, nx))
kx = np.rint(np.fft.fftfreq(nx) * nx)[None, :] * (1.0 / (nx * p)) * np.ones((ny, 1))
fy, fx = ky, kx
fr = np.sqrt(fx * fx + fy * fy)
theta = np.degrees(np.arctan2(fy, fx))
fold = np.minimum(np.abs(theta), 180 - np.abs(theta))
nondc = fr > 0
regions = {"radial": np.ones_like(fr, bool),
           "spreading_wedge": (fold <= 15) & nondc,
           "transverse_wedge": (np.abs(np.abs(theta) - 90) <= 15) & nondc}
assert abs(P.sum() - u.var()) < 1e-10 * u.var()
checked = 0
for r in rows:
    if r["bin"] != "band":
        continue
    lo, hi = float(r["f_lo_per_mm"]), float(r["f_hi_per_mm"])
    sel = regions[r["region"]] & (fr >= lo) & (fr < hi)
    assert int(r["cells"]) == sel.sum(), (r, sel.sum())
    if sel.sum():
        assert abs(float(r["variance_um2"]) - P[sel].sum()) <= 1e-9 * u.var(), (r, P[sel].sum())
        checked += 1
tot = sum(float(r["variance_um2"]) for r in rows if r["region"] == "radial" and r["variance_um2"] not in ("", "nan"))
assert abs(tot - u.var()) < 1e-9 * u.var(), (tot, u.var())
assert checked > 30, checked
print(f"ok: {checked} bins agree with numpy")
