#!/usr/bin/python3
"""The work of bench_metrics (BM_MetricsFullFrame) in plain numpy, for comparison.

Summary (mean, population/sample variance, g1, G1, min, max, 9 percentiles, coverage) + 2-D PSD
(mean removed, |rfft2|²/N², half plane weighted ×2) + radial and ±15° wedge band sums over log bins
(8 per decade). Run with Debian's numpy: /usr/bin/python3 bench/psd_numpy.py [repeats]
"""
import sys
import time

import numpy as np

NY, NX, P_MM = 864, 1536, 15.5e-3


def metrics(t):
    v = t.astype(np.float64).ravel()
    n = v.size
    mean = v.mean()
    d = v - mean
    m2 = np.mean(d * d)
    m3 = np.mean(d * d * d)
    g1 = m3 / m2 ** 1.5
    G1 = np.sqrt(n * (n - 1)) / (n - 2) * g1
    pct = np.percentile(v, [1, 5, 10, 25, 50, 75, 90, 95, 99])
    cov = np.mean(v > 0)
    u = t.astype(np.float64) - mean
    F = np.fft.rfft2(u)
    P = (F.real ** 2 + F.imag ** 2) / (n * n)
    w = np.full(P.shape[1], 2.0)
    w[0] = 1.0
    if NX % 2 == 0:
        w[-1] = 1.0
    P *= w[None, :]
    fy = np.fft.fftfreq(NY, d=P_MM)[:, None]
    fx = np.fft.rfftfreq(NX, d=P_MM)[None, :]
    fr = np.sqrt(fx * fx + fy * fy)
    lo = 1.0 / (max(NY, NX) * P_MM)
    hi = fr.max() * (1 + 1e-9)
    edges = lo * 10 ** (np.arange(0, np.ceil(np.log10(hi / lo) * 8) + 1) / 8)
    edges[-1] = max(edges[-1], hi)
    idx = np.searchsorted(edges, fr, side="right")
    nb = len(edges) + 1
    tan = np.tan(np.radians(15.0))
    afx, afy = np.abs(fx), np.abs(fy)
    spread = (afy <= tan * afx) & (fr > 0)
    trans = (afx <= tan * afy) & (fr > 0)
    radial = np.bincount(idx.ravel(), P.ravel(), nb)
    sw = np.bincount(idx[spread], P[spread], nb)
    tw = np.bincount(idx[trans], P[trans], nb)
    return m2, g1, G1, pct, cov, radial, sw, tw


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    rng = np.random.default_rng(1)
    t = rng.gamma(4.0, 12.5, size=(NY, NX)).astype(np.float32)
    metrics(t)  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = metrics(t)
        times.append(time.perf_counter() - t0)
    m2, radial = out[0], out[5]
    assert abs(radial.sum() - m2) < 1e-9 * m2
    print(f"numpy {np.__version__}: median {1e3 * np.median(times):.1f} ms, "
          f"min {1e3 * min(times):.1f} ms over {repeats} runs ({NY}x{NX} px)")


if __name__ == "__main__":
    main()
