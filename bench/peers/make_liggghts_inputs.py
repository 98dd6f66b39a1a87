#!/usr/bin/python3
"""Inputs for liggghts_seed.in from the data file that `bench_dem_seed ... heap.data` exports:
heap_lig.data (same particles, a box that also holds the roller) and roller.stl (125 flat facets,
R = 5 mm, axis along y over the 1 mm periodic width, nodes on the circle, centre as in
lammps_seed.in). usage: make_liggghts_inputs.py heap.data"""
import math
import sys

lines = open(sys.argv[1]).read().split("\n")
out = []
for line in lines:
    if line.endswith("xlo xhi"):
        line = "-10e-3 5e-3 xlo xhi"
    if line.endswith("zlo zhi"):
        line = "0 11e-3 zlo zhi"
    out.append(line)
open("heap_lig.data", "w").write("\n".join(out))
R, N, cx, cz = 5e-3, 125, -3.7e-3, 5.1e-3
with open("roller.stl", "w") as f:
    f.write("solid roller\n")
    for k in range(N):
        a0, a1 = 2 * math.pi * k / N, 2 * math.pi * (k + 1) / N
        p0 = (cx + R * math.cos(a0), 0.0, cz + R * math.sin(a0))
        p1 = (cx + R * math.cos(a1), 0.0, cz + R * math.sin(a1))
        q0, q1 = (p0[0], 1e-3, p0[2]), (p1[0], 1e-3, p1[2])
        for tri in ((p0, p1, q1), (p0, q1, q0)):
            f.write(" facet normal 0 0 0\n  outer loop\n")
            for v in tri:
                f.write("   vertex %.9e %.9e %.9e\n" % v)
            f.write("  endloop\n endfacet\n")
    f.write("endsolid roller\n")
print("wrote heap_lig.data and roller.stl")
