#!/usr/bin/python3
"""Independent re-implementation of the X-ray forward model (docs/physics.md C.1-C.5) with Debian's
python3-xraylib, numpy and scipy, compared with `layerscope xray curve` for the Ti-6Al-4V fixture
configuration. Only the physics is shared, not the code: the anode self-absorption integral is done
by adaptive quadrature (scipy.integrate.quad) instead of the Dawson closed form, on a plain uniform
energy grid finer than layerscope's (edge breakpoints are not needed at this resolution to ~1e-4).

usage: check_xray_curve.py CURVE.csv
"""
import sys

import numpy as np
import xraylib
from scipy.integrate import quad

KV, TAKEOFF_DEG, C_TW = 50.0, 20.0, 5.4e5
WINDOW = ({"Be": 1.0}, xraylib.ElementDensity(4), 200.0)
PLATFORM = ({"Al": 0.9792, "Mg": 0.010, "Si": 0.006, "Cu": 0.0028, "Cr": 0.002}, 2.70, 2000.0)
CSI = ({"Cs": 132.90545 / 259.8099, "I": 126.90447 / 259.8099}, 4.51, 600.0)
POWDER = ({"Ti": 0.8975, "Al": 0.0625, "V": 0.04}, 4.43)


def mu_rho(comp, e):
    return sum(w * xraylib.CS_Total(xraylib.SymbolToAtomicNumber(el), e) for el, w in comp.items())


def tube(e):
    a = xraylib.CS_Total(74, e) / (C_TW * np.sin(np.radians(TAKEOFF_DEG)))
    val, _ = quad(lambda t: np.exp(-a * (KV * KV - t * t)), e, KV, epsabs=0, epsrel=1e-10, limit=200)
    return 2.0 / (C_TW * e) * val


def main():
    rows = [l for l in open(sys.argv[1]) if not l.startswith("#")]
    data = np.genfromtxt(rows, delimiter=",", names=True)
    energies = np.arange(1.0, KV, 0.02) + 0.01  # midpoint rule, 0.02 keV
    w = []
    mu = []
    for e in energies:
        f = tube(e)
        for comp, rho, t_um in (WINDOW, PLATFORM):
            f *= np.exp(-mu_rho(comp, e) * rho * t_um * 1e-4)
        comp, rho, t_um = CSI
        f *= e * (1 - np.exp(-mu_rho(comp, e) * rho * t_um * 1e-4))
        w.append(f)
        mu.append(mu_rho(POWDER[0], e) * POWDER[1] * 1e-4)  # 1/um
    w = np.array(w) / np.sum(w)
    mu = np.array(mu)
    worst = 0.0
    for d, T in zip(data["depth_um"], data["transmission"]):
        ref = np.sum(w * np.exp(-mu * d))
        worst = max(worst, abs(T - ref) / ref)
    mu0 = np.sum(w * mu) * 1e3
    assert worst < 2e-4, f"T(d) differs by {worst:.2e} (relative)"
    assert abs(data["mu_eff_per_mm"][0] - mu0) < 1e-3 * mu0, (data["mu_eff_per_mm"][0], mu0)
    print(f"ok: T(d) agrees with the independent model to {worst:.1e} relative; mu_eff(0) {mu0:.4f}/mm")


if __name__ == "__main__":
    main()
