"""Files whose headers claim more than they hold, for the reliability cases.

usage: evil_files.py DIR   writes
  huge.tif      float32 map header claiming 100000 x 100000 pixels over 64 bytes
  short.tif     float32 2000 x 2000 header whose strip runs past the end of the file
  huge16.tif    16-bit detector page claiming 100000 x 100000 pixels (a stack)
  nostorage.h5  a layerscope layer file: /layers/x/depth 100000 x 100000 and /layers/y/depth
                3000 x 3000, neither ever written
  nan.dump      a LAMMPS dump whose atom 2 has x = nan (line 11)
  huge_particles.h5  a particle state whose /particles columns claim 2^40 values, never written
  array_attr.h5      a two-particle state whose attribute period_y_m holds 64 values, not one
"""
import os
import struct
import sys

import h5py


def tiff(path, w, h, nbytes, bits=32, fmt=3):
    tags = [(256, 4, w), (257, 4, h), (258, 3, bits), (259, 3, 1), (262, 3, 1), (273, 4, 0),
            (277, 3, 1), (278, 4, h), (279, 4, nbytes), (339, 3, fmt)]
    data_off = 8 + 2 + 12 * len(tags) + 4
    out = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", len(tags))
    for tag, typ, val in tags:
        val = data_off if tag == 273 else val
        out += struct.pack("<HHI", tag, typ, 1)
        out += struct.pack("<HH", val, 0) if typ == 3 else struct.pack("<I", val)
    out += struct.pack("<I", 0) + bytes(min(nbytes, 64))
    open(path, "wb").write(out)


d = sys.argv[1]
tiff(os.path.join(d, "huge.tif"), 100000, 100000, 64)
tiff(os.path.join(d, "short.tif"), 2000, 2000, 2000 * 2000 * 4)
tiff(os.path.join(d, "huge16.tif"), 100000, 100000, 64, bits=16, fmt=1)
with h5py.File(os.path.join(d, "nostorage.h5"), "w") as f:
    f.attrs["format"] = "layerscope-layers/1"
    for name, n in (("x", 100000), ("y", 3000)):
        g = f.create_group("layers/" + name)
        g.attrs["pixel_size_um"] = 15.5
        g.create_dataset("depth", shape=(n, n), dtype="f4")
with open(os.path.join(d, "nan.dump"), "w") as f:
    f.write("ITEM: UNITS\nsi\nITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\n"
            "ITEM: BOX BOUNDS pp pp ff\n0 1e-3\n0 1e-3\n0 1e-3\nITEM: ATOMS id x y z radius\n"
            "1 1e-4 1e-4 2e-5 1.5e-5\n2 nan 2e-4 2e-5 1.5e-5\n")
with h5py.File(os.path.join(d, "huge_particles.h5"), "w") as f:
    for c in ("x", "y", "z", "radius"):
        f.create_dataset("particles/" + c, shape=(2**40,), dtype="f8")
with h5py.File(os.path.join(d, "array_attr.h5"), "w") as f:
    for c, v in (("x", [1e-4, 3e-4]), ("y", [1e-4, 1e-4]), ("z", [2e-5, 2e-5]),
                 ("radius", [1.5e-5, 1.5e-5])):
        f["particles/" + c] = v
    f["particles"].attrs["period_y_m"] = [1e-3] * 64
