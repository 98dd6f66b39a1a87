#!/usr/bin/python3
"""Plain python3-tifffile + numpy peer of `layerscope xray invert`'s reduction: sum every frame of
each stack in float64 (page by page), then T = (S - D)/(B - D). usage: xray_numpy.py DARK BASE SAMPLE"""
import sys
import time

import numpy as np
import tifffile


def stack_sum(path):
    with tifffile.TiffFile(path) as tf:
        acc = None
        for page in tf.pages:
            a = page.asarray().astype(np.float64)
            acc = a if acc is None else acc + a
        return acc, len(tf.pages)


t0 = time.perf_counter()
(d, nd), (b, nb), (s, ns) = (stack_sum(p) for p in sys.argv[1:4])
T = (s / ns - d / nd) / (b / nb - d / nd)
dt = time.perf_counter() - t0
print(f"numpy+tifffile: {nd + nb + ns} frames in {dt:.2f} s ({(nd + nb + ns) / dt:.1f} frames/s), "
      f"median T {np.median(T):.4f}")
