#!/usr/bin/python3
"""Checks `layerscope xray budget` for the Ti-6Al-4V fixture against an independent model (the
forward model of check_xray_curve.py, xraylib + scipy quadrature): the shifts of the take-off angle
at 35 deg and of 500 mm of dry air, recomputed here by inverting the nominal T(d) with the perturbed
model (scipy's brentq), and the budget's combined rows as root-sum-squares of its own lines.

usage: check_xray_budget.py BUDGET.csv
"""
import csv
import sys

import numpy as np
import xraylib
from scipy.optimize import brentq

import check_xray_curve as m

AIR = ({"C": 0.000124, "N": 0.755268, "O": 0.231781, "Ar": 0.012827}, 1.205e-3)


def model(takeoff_deg=20.0, air_mm=0.0):
    m.TAKEOFF_DEG = takeoff_deg
    energies = np.arange(1.0, m.KV, 0.02) + 0.01
    w, mu = [], []
    for e in energies:
        f = m.tube(e)
        for comp, rho, t_um in (m.WINDOW, m.PLATFORM):
            f *= np.exp(-m.mu_rho(comp, e) * rho * t_um * 1e-4)
        f *= np.exp(-m.mu_rho(AIR[0], e) * AIR[1] * air_mm * 0.1)
        comp, rho, t_um = m.CSI
        f *= e * (1 - np.exp(-m.mu_rho(comp, e) * rho * t_um * 1e-4))
        w.append(f)
        mu.append(m.mu_rho(m.POWDER[0], e) * m.POWDER[1] * 1e-4)
    w = np.array(w) / np.sum(w)
    mu = np.array(mu)
    return lambda d: np.sum(w * np.exp(-mu * d))


def main():
    rows = list(csv.DictReader(l for l in open(sys.argv[1]) if not l.startswith("#")))
    nominal = model()
    for key, perturbed in [("source.take_off_angle_deg", model(takeoff_deg=35.0)),
                           ("source.air_path_mm", model(air_mm=500.0))]:
        for r in [r for r in rows if r["input"] == key and float(r["depth_um"]) > 0]:
            d = float(r["depth_um"])
            ref = brentq(lambda t: perturbed(t) - nominal(d), -100, 2000, xtol=1e-10) - d
            got = float(r["shift_hi_um"])
            assert abs(got - ref) <= 0.01 * abs(ref) + 2e-3, (key, d, got, ref)
            print(f"ok: {key} at {d:g} um: shift {got:.4f} um, independent {ref:.4f} um")
    depths = sorted({float(r["depth_um"]) for r in rows})
    for d in depths:
        combined = ("rss_bound", "lhs_worst", "combined_standard")
        lines = [r for r in rows if float(r["depth_um"]) == d and r["input"] not in combined]
        rss = np.sqrt(sum(float(r["bound_um"]) ** 2 for r in lines))
        u = np.sqrt(sum(float(r["standard_um"]) ** 2 for r in lines))
        got = {r["input"]: r for r in rows if float(r["depth_um"]) == d}
        assert abs(float(got["rss_bound"]["bound_um"]) - rss) <= 1e-9 * max(1, rss), (d, rss)
        assert abs(float(got["combined_standard"]["standard_um"]) - u) <= 1e-9 * max(1, u), (d, u)
        assert float(got["lhs_worst"]["bound_um"]) >= 0
        for r in lines:  # GUM: u_i = |c_i| (hi - lo) / sqrt(12)
            c = float(r["sensitivity_um_per_unit"])
            width = float(r["hi"]) - float(r["lo"])
            assert abs(float(r["standard_um"]) - abs(c) * width / np.sqrt(12)) <= 1e-9 + 1e-9 * abs(c * width)
    print(f"ok: combined rows are the root-sum-squares of {len(lines)} lines at {len(depths)} depths")


if __name__ == "__main__":
    main()
