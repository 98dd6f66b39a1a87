"""Checks of `layerscope dem spread` outputs, computed from the particles and map in the files
(h5py + numpy; the roller geometry from the stored configuration).

usage: check_spread.py LOW.h5 [HIGH.h5]
  every file: counts conserved (bed + heap + lost = initial, /particles holds bed + heap), no
  particle centre below the substrate or penetrating it by half its radius, none inside the parked
  roller beyond half its radius;
  LOW (low surface energy): mean effective depth in [20, 80] um, coverage (depth > 0) > 0.8;
  HIGH: mean effective depth below 0.75 x that of LOW (cohesion trend at 0 rpm).
"""
import sys
import tomllib

import h5py
import numpy as np


def check(path):
    f = h5py.File(path, "r")
    cfg = tomllib.loads(f.attrs["config"])
    run = f["run"].attrs
    p = f["particles"]
    x, z, r = p["x"][()], p["z"][()], p["radius"][()]
    n0, bed, heap, lost = (int(run[k]) for k in
                           ("particles_initial", "particles_in_bed", "particles_in_heap", "particles_lost"))
    assert bed + heap + lost == n0, (bed, heap, lost, n0)
    assert len(x) == bed + heap, (len(x), bed, heap)
    L = cfg["geometry"]["bed_length_mm"] * 1e-3
    assert (x < L).sum() == bed, ((x < L).sum(), bed)
    assert (z > 0).all() and (z - r > -0.5 * r).all(), "a particle is below the substrate"
    R = 0.5 * cfg["spreader"]["diameter_mm"] * 1e-3
    gap = cfg["geometry"]["gap_um"] * 1e-6
    cx = f["roller_forces"]["centre_x_m"][-1]
    dist = np.hypot(x - cx, z - (gap + R))
    assert (dist > R - 0.5 * r).all(), f"particle inside the roller: {(R - dist).max()} m"
    d = f["layers"][list(f["layers"].keys())[0]]["depth"][()].astype(np.float64)
    t = f["roller_forces"]["time_s"][()]
    assert len(t) > 10 and np.all(np.diff(t) > 0)
    print(f"{path}: {n0} particles = {bed} bed + {heap} heap + {lost} lost; mean {d.mean():.4g} um, "
          f"coverage {(d > 0).mean():.3f}, peak roller |Fz| {np.abs(f['roller_forces']['force_z_n'][()]).max():.3g} N")
    return d.mean(), (d > 0).mean()


low = check(sys.argv[1])
assert 20 <= low[0] <= 80, low
assert low[1] > 0.8, low
if len(sys.argv) > 2:
    high = check(sys.argv[2])
    assert high[0] < 0.75 * low[0], (high, low)
    print(f"cohesion trend: {high[0]:.4g} um at high vs {low[0]:.4g} um at low surface energy")
