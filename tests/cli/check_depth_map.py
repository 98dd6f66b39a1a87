"""Independent reference for `layerscope dem depth` (docs/physics.md B): parses the particle file
itself (LAMMPS dump: last snapshot; or CSV x,y,z,r), casts the vertical rays of the fine grid
with numpy, block-averages, and compares with the layer layerscope wrote.

usage: check_depth_map.py PARTICLES LAYER.h5  (PARTICLES: dump, CSV, or layerscope .h5 /particles) [--scale METRES_PER_UNIT] [--volume-check]
"""
import gzip
import sys

import h5py
import numpy as np


def read_particles(path, scale):
    if path.endswith(".h5"):
        with h5py.File(path, "r") as f:
            p = f["particles"]
            return p["x"][()], p["y"][()], p["radius"][()]
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        lines = [l.rstrip("\n") for l in f]
    if lines[0].startswith("ITEM:"):
        units = 1.0
        last = None
        i = 0
        while i < len(lines):
            if lines[i].startswith("ITEM: UNITS"):
                units = {"si": 1.0, "micro": 1e-6, "nano": 1e-9, "cgs": 1e-2}[lines[i + 1].strip()]
            if lines[i].startswith("ITEM: NUMBER OF ATOMS"):
                n = int(lines[i + 1])
            if lines[i].startswith("ITEM: ATOMS"):
                cols = lines[i].split()[2:]
                rows = np.array([[float(v) for v in l.split()] for l in lines[i + 1:i + 1 + n]])
                last = (cols, rows, units)
                i += n
            i += 1
        cols, rows, units = last
        get = lambda c: rows[:, cols.index(c)]
        r = get("radius") if "radius" in cols else 0.5 * get("diameter")
        return get("x") * units, get("y") * units, r * units
    rows = [l for l in lines if l.strip() and not l.startswith("#")]
    head = rows[0].split(",")
    data = np.array([[float(v) for v in l.split(",")] for l in rows[1:]])
    get = lambda c: data[:, head.index(c)]
    return get("x") * scale, get("y") * scale, get("r") * scale


def main():
    args = sys.argv[1:]
    scale = float(args[args.index("--scale") + 1]) if "--scale" in args else 1.0
    x, y, r = read_particles(args[0], scale)
    f = h5py.File(args[1], "r")
    name = list(f["layers"].keys())[0]
    g = f["layers"][name]
    got = g["depth"][()].astype(np.float64)
    p = g.attrs["pixel_size_um"] * 1e-6
    n = int(g.attrs["provenance_subsample"])
    x0 = float(g.attrs["provenance_window_x_mm"].split()[0]) * 1e-3
    y0 = float(g.attrs["provenance_window_y_mm"].split()[0]) * 1e-3
    period = float(g.attrs["provenance_periodic_y_mm"]) * 1e-3
    ny, nx = got.shape
    h = p / n
    xs = x0 + (np.arange(nx * n) + 0.5) * h
    ys = y0 + (np.arange(ny * n) + 0.5) * h
    fine = np.zeros((ny * n, nx * n))
    shifts = [-period, 0.0, period] if period > 0 else [0.0]
    for xk, yk, rk in zip(x, y, r):
        if period > 0:
            yk = yk - period * np.floor((yk - y0) / period)
        for s in shifts:
            yc = yk + s
            ix = np.nonzero(np.abs(xs - xk) < rk)[0]
            iy = np.nonzero(np.abs(ys - yc) < rk)[0]
            if len(ix) == 0 or len(iy) == 0:
                continue
            dx = xs[ix][None, :] - xk
            dy = ys[iy][:, None] - yc
            c2 = rk * rk - dx * dx - dy * dy
            fine[np.ix_(iy, ix)] += 2 * np.sqrt(np.clip(c2, 0, None))
    ref = fine.reshape(ny, n, nx, n).mean(axis=(1, 3)) * 1e6
    err = np.abs(got - ref).max()
    tol = 1e-5 * max(1.0, ref.max())
    print(f"{name}: {nx} x {ny} px, reference mean {ref.mean():.6g} um, max |diff| {err:.3g} um")
    assert err <= tol, (err, tol)
    if "--volume-check" in args:
        # Spheres wholly inside the window in x (periodic in y): their volume is all in the map.
        inside = (x - r >= x0) & (x + r <= x0 + nx * p)
        if inside.all():
            v = (4.0 / 3.0 * np.pi * r ** 3).sum()
            got_v = got.sum() * 1e-6 * p * p
            print(f"volume {got_v:.6g} m^3 vs spheres {v:.6g} m^3")
            assert abs(got_v / v - 1) < 2e-3, (got_v, v)


main()
