#!/usr/bin/env python3
"""Independent cross-check: simply supported square plate, OpenSees ShellMITC4
vs Navier series (Kirchhoff and Mindlin).  Single process, small models."""
import ctypes
import importlib.metadata
import importlib.util
import os
import sys
import time

import numpy as np

# --- import workaround -------------------------------------------------------
# The openseespylinux wheel bundles lib/libblas.so.3, but the bundled
# liblapack.so.3 (a dependency of opensees.so) has no RUNPATH, so the dynamic
# loader cannot find libblas.so.3 (RUNPATH of opensees.so is not transitive).
# Preloading the *bundled* libblas.so.3 globally fixes the import without
# touching the system.
_spec = importlib.util.find_spec("openseespylinux")
if _spec is not None:
    _lib = os.path.join(os.path.dirname(_spec.origin), "lib", "libblas.so.3")
    if os.path.exists(_lib):
        ctypes.CDLL(_lib, mode=ctypes.RTLD_GLOBAL)
import openseespy.opensees as ops  # noqa: E402

# --- data ---------------------------------------------------------------------
E, NU = 2.1e11, 0.3
A = B = 1.0
P = 1000.0
Q = 1000.0
G = E / (2.0 * (1.0 + NU))
KAPPA = 5.0 / 6.0
NSER = 600


def Dof(h):
    return E * h**3 / (12.0 * (1.0 - NU**2))


# --- Navier series --------------------------------------------------------------
def navier_centre(load, h, mindlin=False, x=0.5 * A, y=0.5 * B):
    m = np.arange(1, NSER + 1, dtype=float)[:, None]
    n = np.arange(1, NSER + 1, dtype=float)[None, :]
    am, bn = m * np.pi / A, n * np.pi / B
    k2 = am**2 + bn**2
    if load == "point":
        qmn = 4.0 * P / (A * B) * np.sin(m * np.pi / 2) * np.sin(n * np.pi / 2)
    elif load == "uniform":
        odd = (m % 2 == 1) & (n % 2 == 1)
        qmn = np.where(odd, 16.0 * Q / (np.pi**2 * m * n), 0.0)
    else:
        raise ValueError(load)
    term = qmn / (Dof(h) * k2**2)
    if mindlin:
        term = term + qmn / (KAPPA * G * h * k2)
    return float(np.sum(term * np.sin(am * x) * np.sin(bn * y)))


# --- OpenSees model ---------------------------------------------------------------
def opensees_centre(ne, h, load):
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    dx, dy = A / ne, B / ne
    tag = lambda i, j: j * (ne + 1) + i + 1  # noqa: E731
    for j in range(ne + 1):
        for i in range(ne + 1):
            t = tag(i, j)
            ops.node(t, i * dx, j * dy, 0.0)
            xe = i == 0 or i == ne
            ye = j == 0 or j == ne
            uz = 1 if (xe or ye) else 0
            rx = 1 if xe else 0          # x = 0, a: rotation about edge normal (x) fixed
            ry = 1 if ye else 0          # y = 0, b: rotation about edge normal (y) fixed
            ops.fix(t, 1, 1, uz, rx, ry, 1)  # ux, uy, rz fixed everywhere
    ops.section("ElasticMembranePlateSection", 1, E, NU, h, 0.0)
    e = 0
    for j in range(ne):
        for i in range(ne):
            e += 1
            ops.element("ShellMITC4", e, tag(i, j), tag(i + 1, j),
                        tag(i + 1, j + 1), tag(i, j + 1), 1)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    c = tag(ne // 2, ne // 2)
    if load == "point":
        ops.load(c, 0.0, 0.0, -P, 0.0, 0.0, 0.0)
    else:
        f = np.zeros((ne + 1, ne + 1))
        fe = Q * dx * dy / 4.0
        f[:-1, :-1] += fe
        f[1:, :-1] += fe
        f[1:, 1:] += fe
        f[:-1, 1:] += fe
        for j in range(ne + 1):
            for i in range(ne + 1):
                ops.load(tag(i, j), 0.0, 0.0, -f[i, j], 0.0, 0.0, 0.0)
    ops.system("UmfPack")
    ops.numberer("RCM")
    ops.constraints("Plain")
    ops.integrator("LoadControl", 1.0)
    ops.algorithm("Linear")
    ops.analysis("Static")
    ok = ops.analyze(1)
    if ok != 0:
        raise RuntimeError(f"analyze failed ne={ne} h={h} {load}")
    w = -ops.nodeDisp(c, 3)
    ops.wipe()
    return w


# --- our code's reported relative errors (from the brief) ---------------------
OURS = {
    "point":   {10: -2.39e-3, 20: 4.85e-4, 40: 1.66e-3, 80: 2.21e-3},   # vs Kirchhoff
    "uniform": {10: -2.75e-3, 20: -2.89e-4, 40: 3.17e-4, 80: 4.68e-4},  # vs Kirchhoff
    "thick":   {10: -1.34e-3, 20: -3.30e-4, 40: -8.22e-5},              # vs Mindlin
}


def main():
    print(f"openseespy {importlib.metadata.version('openseespy')}, "
          f"OpenSees {ops.version() if hasattr(ops, 'version') else '?'}, "
          f"numpy {np.__version__}, python {sys.version.split()[0]}")
    print()
    h1, h3 = 0.01, 0.2
    # references
    wKp = navier_centre("point", h1)
    wKu = navier_centre("uniform", h1)
    wMu = navier_centre("uniform", h1, mindlin=True)
    wKt = navier_centre("uniform", h3)
    wMt = navier_centre("uniform", h3, mindlin=True)
    cp = wKp * Dof(h1) / (P * A**2)
    cu = wKu * Dof(h1) / (Q * A**4)
    print(f"Sanity: w_point D/(P a^2) = {cp:.7f} (expect ~0.01160)")
    print(f"        w_unif  D/(q a^4) = {cu:.7f} (expect ~0.00406)")
    assert abs(cp - 0.01160) < 1e-5, cp
    assert abs(cu - 0.00406) < 1e-5, cu
    print("References (centre deflection, m):")
    print(f"  (1) point,  h=0.01 Kirchhoff      {wKp:.10e}")
    print(f"  (2) unif.,  h=0.01 Kirchhoff      {wKu:.10e}")
    print(f"  (2) unif.,  h=0.01 Mindlin        {wMu:.10e}  (M/K = {wMu / wKu:.6f})")
    print(f"  (3) unif.,  h=0.20 Kirchhoff      {wKt:.10e}")
    print(f"  (3) unif.,  h=0.20 Mindlin        {wMt:.10e}  (M/K = {wMt / wKt:.6f})")
    print()

    res = {"point": {}, "uniform": {}, "thick": {}}
    for ne in (10, 20, 40, 80):
        t0 = time.time()
        res["point"][ne] = opensees_centre(ne, h1, "point")
        res["uniform"][ne] = opensees_centre(ne, h1, "uniform")
        if ne <= 40:
            res["thick"][ne] = opensees_centre(ne, h3, "uniform")
        print(f"  ne={ne:3d} solved in {time.time() - t0:.2f} s")
    print()

    def table(title, key, refs):
        print(title)
        hdr = f"{'mesh':>7} | {'w_OpenSees [m]':>16} |"
        for name, _ in refs:
            hdr += f" {'OPS vs ' + name:>14} |"
        hdr += f" {'ours':>10} | {'|OPS-ours|':>10}"
        print(hdr)
        print("-" * len(hdr))
        maxd = 0.0
        for ne, w in res[key].items():
            line = f"{ne:3d}x{ne:<3d} | {w:16.10e} |"
            errs = []
            for _, r in refs:
                errs.append(w / r - 1.0)
                line += f" {errs[-1]:+14.3e} |"
            o = OURS[key][ne]
            # 'ours' is referenced to the FIRST reference listed
            d = abs(errs[0] - o)
            maxd = max(maxd, d)
            line += f" {o:+10.3e} | {d:10.2e}"
            print(line)
        print(f"  max |OPS - ours| (relative, vs {refs[0][0]}) = {maxd:.2e}")
        print()
        return maxd

    d1 = table("(1) Point load P=1000 N at centre, h=0.01 (a/h=100): centre deflection",
               "point", [("Kirchhoff", wKp)])
    d2 = table("(2) Uniform q=1000 Pa, h=0.01 (a/h=100): centre deflection",
               "uniform", [("Kirchhoff", wKu), ("Mindlin", wMu)])
    d3 = table("(3) Uniform q=1000 Pa, h=0.2 (a/h=5): centre deflection",
               "thick", [("Mindlin", wMt)])
    print(f"Summary max |OPS - ours|: (1) {d1:.2e}  (2) {d2:.2e}  (3) {d3:.2e}")
    print(f"Thick plate Mindlin/Kirchhoff centre deflection ratio: {wMt / wKt:.6f}")


if __name__ == "__main__":
    main()
