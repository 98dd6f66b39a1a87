"""The same-physics cross-check against LAMMPS (tests/cli/lammps_cases.sh).

usage:
  lammps_exact.py make OUT.data [--roller]   a cohesionless state (numpy): 280 polydisperse
      spheres (radius about 10-20 um, 4430 kg/m^3) packed with closest gaps of -0.3 to 0.6 um
      (a third overlapping) on the substrate in a 0.2 mm periodic box, with random velocities and
      spins, so that pair, substrate, friction and periodic-image contacts act from the first step
  lammps_exact.py forces LMP.dump OURS.h5 TOL    step-1 forces and torques, relative to the
      largest force (torque) magnitude, per particle by id
  lammps_exact.py positions LMP.dump OURS.h5 TOL  positions after N steps (m), minimum image in y
  lammps_exact.py replicate IN.data OUT.data  the state three times side by side in a width of 3 W
  lammps_exact.py copies LMP.dump OURS.h5 TOL  OURS (width W) against every copy of a LAMMPS run
      of the replicated state: positions (m) and forces (relative to the largest)
The dumps are LAMMPS's own (ITEM: ATOMS id x y z ... fx fy fz tqx tqy tqz); OURS is a dem spread
checkpoint (/particles with x ... fx ... tx ... and id).
"""
import os
import sys

import h5py
import numpy as np

# Periodic width (m): 0.2 mm, or EXACT_WIDTH_M (48e-6: 1.2 x the largest diameter, where a pair
# may touch through two images).
W = float(os.environ.get("EXACT_WIDTH_M", "0.2e-3"))


def make(path, roller):
    rng = np.random.default_rng(7)
    pitch = 42e-6
    rows = 5 if W > 2 * pitch else 1
    px = pitch if rows > 1 else 28e-6  # (narrow: neighbours in x half a period apart touch)
    cols, layers = 14, 20 // rows
    atoms = []
    for k in range(layers):
        for j in range(rows):
            for i in range(cols):
                r = rng.uniform(10e-6, 20e-6)
                x = 0.1e-3 + i * px + rng.uniform(-0.5e-6, 0.5e-6)
                y = (j * pitch + 0.5 * pitch * (k % 2) + rng.uniform(-0.5e-6, 0.5e-6)) % W
                if rows == 1:  # narrow: neighbours half a period apart touch through two images
                    y = ((i % 2) * W / 2 + rng.uniform(-0.2e-6, 0.2e-6)) % W
                z = 20.5e-6 + k * pitch + rng.uniform(0, 0.5e-6)
                atoms.append((x, y, z, r))
    a = np.array(atoms)
    # Each sphere's closest gap set to U(-0.3, 0.6) um: about a third overlap at t = 0, so the
    # first step has pair, substrate and periodic-image contacts.
    for n in range(len(a)):
        d = a[:, :3] - a[n, :3]
        d[:, 1] -= W * np.round(d[:, 1] / W)
        dist = np.sqrt((d ** 2).sum(1))
        dist[n] = np.inf
        gap = (dist - a[:, 3] - a[n, 3]).min()
        a[n, 3] += gap - rng.uniform(-0.3e-6, 0.6e-6)
        a[n, 3] = min(a[n, 3], W / 2.4)  # (narrow: the period stays 1.2 x the largest diameter)
        if a[n, 2] - a[n, 3] < 0.6e-6:  # the bottom layer: onto the substrate
            a[n, 3] = a[n, 2] - rng.uniform(-0.3e-6, 0.6e-6)
    assert (a[:, 3] > 5e-6).all()
    v = rng.normal(0, 0.03, size=(len(a), 3))
    v[:, 2] -= 0.05  # falling onto the pack and the substrate
    w = rng.normal(0, 300.0, size=(len(a), 3))
    if roller:  # pushed towards the roller behind the pack
        v[:, 0] -= 0.1
    with open(path, "w") as f:
        f.write("cross-check state (numpy)\n\n%d atoms\n1 atom types\n\n" % len(a))
        f.write("0 1.5e-3 xlo xhi\n0 %.17g ylo yhi\n0 1e-3 zlo zhi\n\nAtoms # sphere\n\n" % W)
        for n, (x, y, z, r) in enumerate(a):
            f.write("%d 1 %.17g 4430 %.17g %.17g %.17g\n" % (n + 1, 2 * r, x, y, z))
        f.write("\nVelocities\n\n")
        for n in range(len(a)):
            f.write("%d %.17g %.17g %.17g %.17g %.17g %.17g\n" % ((n + 1,) + tuple(v[n]) + tuple(w[n])))
    two = 0  # pairs overlapping through two images
    for n in range(len(a)):
        d = a[n + 1:, :3] - a[n, :3]
        hits = 0
        for m in (-1, 0, 1):
            e = d.copy()
            e[:, 1] += m * W - W * np.round(d[:, 1] / W)
            hits = hits + (np.sqrt((e ** 2).sum(1)) < a[n + 1:, 3] + a[n, 3])
        two += int((hits > 1).sum())
    print(len(a), "atoms,", two, "pairs overlapping through two images")


def read_dump(path):
    """The last snapshot of a LAMMPS dump as {column: array}, sorted by id."""
    lines = open(path).read().split("\n")
    starts = [i for i, l in enumerate(lines) if l.startswith("ITEM: TIMESTEP")]
    s = starts[-1]
    n = int(lines[s + 3])
    head = [i for i in range(s, len(lines)) if lines[i].startswith("ITEM: ATOMS")][0]
    names = lines[head].split()[2:]
    data = np.array([[float(t) for t in lines[head + 1 + k].split()] for k in range(n)])
    data = data[np.argsort(data[:, names.index("id")])]
    return {c: data[:, k] for k, c in enumerate(names)}, int(lines[s + 1])


def ours(path):
    p = h5py.File(path, "r")["particles"]
    order = np.argsort(p["id"][()])
    return {k: p[k][()][order] for k in p.keys() if p[k].shape == p["id"].shape}


def check_forces(dump, h5, tol):
    L, step = read_dump(dump)
    O = ours(h5)
    assert np.array_equal(L["id"].astype(int), O["id"] + (1 - O["id"].min()) if O["id"].min() < 1 else O["id"])
    F = np.stack([L["fx"], L["fy"], L["fz"]], 1)
    T = np.stack([L["tqx"], L["tqy"], L["tqz"]], 1)
    f = np.stack([O["fx"], O["fy"], O["fz"]], 1)
    t = np.stack([O["tx"], O["ty"], O["tz"]], 1)
    ef = np.abs(f - F).max() / np.abs(F).max()
    et = np.abs(t - T).max() / np.abs(T).max()
    print("step %d: max |F_ours - F_lammps| / max |F| = %.3g, torques %.3g (largest force %.3g N)"
          % (step, ef, et, np.abs(F).max()))
    assert ef <= tol and et <= tol, (ef, et, tol)


def check_positions(dump, h5, tol):
    L, step = read_dump(dump)
    O = ours(h5)
    d = np.stack([O["x"] - L["x"], O["y"] - L["y"], O["z"] - L["z"]], 1)
    d[:, 1] -= W * np.round(d[:, 1] / W)
    e = np.abs(d).max()
    print("step %d: max position difference %.3g m over %d particles" % (step, e, len(d)))
    assert e <= tol, (e, tol)


def replicate(src, dst):
    lines = open(src).read().split("\n")
    atoms, vel, sec = [], [], None
    for l in lines:
        sec = "a" if l.startswith("Atoms") else "v" if l.startswith("Velocities") else sec
        t = l.split()
        if len(t) == 7 and sec == "a":
            atoms.append(t)
        elif len(t) == 7 and sec == "v":
            vel.append(t)
    n = len(atoms)
    with open(dst, "w") as f:
        f.write("the state of %s three times across\n\n%d atoms\n1 atom types\n\n" % (src, 3 * n))
        f.write("0 1.5e-3 xlo xhi\n0 %.17g ylo yhi\n0 1e-3 zlo zhi\n\nAtoms # sphere\n\n" % (3 * W))
        for c in range(3):
            for t in atoms:
                f.write("%d 1 %s %s %s %.17g %s\n" % (int(t[0]) + c * n, t[2], t[3], t[4], float(t[5]) + c * W, t[6]))
        f.write("\nVelocities\n\n")
        for c in range(3):
            for t in vel:
                f.write("%d %s\n" % (int(t[0]) + c * n, " ".join(t[1:])))


def check_copies(dump, h5, tol):
    L, step = read_dump(dump)
    O = ours(h5)
    n = len(O["x"])
    assert len(L["x"]) == 3 * n
    F = np.abs(np.stack([L["fx"], L["fy"], L["fz"]], 1)).max()
    ep = ef = 0.0
    for c in range(3):
        s = slice(c * n, (c + 1) * n)
        d = np.stack([O["x"] - L["x"][s], O["y"] - L["y"][s], O["z"] - L["z"][s]], 1)
        d[:, 1] -= W * np.round(d[:, 1] / W)
        ep = max(ep, np.abs(d).max())
        f = np.stack([O["fx"] - L["fx"][s], O["fy"] - L["fy"][s], O["fz"] - L["fz"][s]], 1)
        ef = max(ef, np.abs(f).max() / F)
    print("step %d against the 3 copies: max position difference %.3g m, forces %.3g of the largest"
          % (step, ep, ef))
    assert ep <= tol and ef <= tol, (ep, ef, tol)


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "make":
        make(sys.argv[2], "--roller" in sys.argv)
    elif cmd == "forces":
        check_forces(sys.argv[2], sys.argv[3], float(sys.argv[4]))
    elif cmd == "replicate":
        replicate(sys.argv[2], sys.argv[3])
    elif cmd == "copies":
        check_copies(sys.argv[2], sys.argv[3], float(sys.argv[4]))
    elif cmd == "positions":
        check_positions(sys.argv[2], sys.argv[3], float(sys.argv[4]))
