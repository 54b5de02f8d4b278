#!/usr/bin/env python3
"""Independent cross-check with OpenSeesPy (ShellMITC4) of a 40 m simply
supported single-cell concrete box girder: lowest 10 natural frequencies and
the mid-span deflection under 1 MN on the two web tops.

Usage:  python scripts/opensees_box_peer.py [h ...]   (default: 0.8 0.5; pip install openseespy numpy)
Units: m, N, kg, s.  One model at a time, single process.
"""
import ctypes
import importlib.metadata
import importlib.util
import math
import os
import sys
import time

import numpy as np

# --- import workaround (bundled liblapack cannot find bundled libblas) ------
_spec = importlib.util.find_spec("openseespylinux")
if _spec is not None:
    _lib = os.path.join(os.path.dirname(_spec.origin), "lib", "libblas.so.3")
    if os.path.exists(_lib):
        ctypes.CDLL(_lib, mode=ctypes.RTLD_GLOBAL)
import openseespy.opensees as ops  # noqa: E402

# --- data ---------------------------------------------------------------------
L = 40.0
E, NU, RHO = 3.45e10, 0.2, 2600.0
T_DECK, T_BOT, T_WEB, T_DIA = 0.25, 0.22, 0.40, 0.8
HW = 2.4 - (0.25 + 0.22) / 2.0          # 2.165 m, deck mid-surface to bottom mid-surface
Y_KEYS = [-5.55, -3.25, 3.25, 5.55]
P_TOTAL = 1.0e6

OURS = {
    0.8: dict(f=[3.1833, 7.7712, 9.3822, 10.3398, 12.2353, 15.4913, 17.8884,
                 19.0525, 19.6446, 19.9453],
              labels=["vertical bending", "lateral", "torsion", "vertical bending",
                      "vertical bending", "torsion", "vertical bending",
                      "distortion", "distortion", "distortion"],
              ndof=10001, w=None),
    0.5: dict(f=[3.1795, 7.7023, 9.3133, 10.2502, 12.0723, 15.3275, 17.6991,
                 18.8250, 19.4186, 19.7949],
              labels=None, ndof=23945, w=8.07),
}


def out(*a):
    print(*a, flush=True)


# --- mesh ---------------------------------------------------------------------
class Mesh:
    def __init__(self, h):
        self.h = h
        self.ns = math.ceil(L / h - 1e-9)
        nc = math.ceil(2.3 / h - 1e-9)
        nd = math.ceil(6.5 / h - 1e-9)
        if nd % 2:
            nd += 1
        self.nc, self.nd = nc, nd
        self.nw = max(2, math.ceil(HW / h - 1e-9))
        yd = list(np.linspace(Y_KEYS[0], Y_KEYS[1], nc + 1))
        yd += list(np.linspace(Y_KEYS[1], Y_KEYS[2], nd + 1))[1:]
        yd += list(np.linspace(Y_KEYS[2], Y_KEYS[3], nc + 1))[1:]
        self.yd = np.array(yd)
        self.yb = np.linspace(-3.25, 3.25, nd + 1)
        self.iwr, self.iwl = nc, nc + nd       # deck indices of right/left web
        assert abs(self.yd[self.iwr] + 3.25) < 1e-12 and abs(self.yd[self.iwl] - 3.25) < 1e-12
        self.xs = np.linspace(0.0, L, self.ns + 1)

        self.coords = {}    # tag -> (x,y,z)
        self.key = {}       # key -> tag
        self.quads = []     # (n1,n2,n3,n4,thickness)
        tag = 0

        def new(k, xyz):
            nonlocal tag
            tag += 1
            self.key[k] = tag
            self.coords[tag] = xyz
            return tag

        # nodes, numbered station by station (diaphragm interior nodes in their
        # station's block) to keep the bandwidth small
        for s, x in enumerate(self.xs):
            for j, y in enumerate(self.yd):
                new(("d", s, j), (x, y, 0.0))
            for i, y in enumerate(self.yb):
                new(("b", s, i), (x, y, -HW))
            for side, y in (("R", -3.25), ("L", 3.25)):
                for l in range(1, self.nw):
                    new(("w", side, s, l), (x, y, -HW * l / self.nw))
            if s in (0, self.ns):
                for i in range(1, nd):
                    for l in range(1, self.nw):
                        new(("p", s, i, l), (x, self.yb[i], -HW * l / self.nw))

        def web(side, s, l):
            if l == 0:
                return self.key[("d", s, self.iwr if side == "R" else self.iwl)]
            if l == self.nw:
                return self.key[("b", s, 0 if side == "R" else nd)]
            return self.key[("w", side, s, l)]

        self.web = web

        for s in range(self.ns):
            # deck + cantilevers
            for j in range(len(self.yd) - 1):
                self.quads.append((self.key[("d", s, j)], self.key[("d", s + 1, j)],
                                   self.key[("d", s + 1, j + 1)], self.key[("d", s, j + 1)],
                                   T_DECK))
            # bottom slab
            for i in range(nd):
                self.quads.append((self.key[("b", s, i)], self.key[("b", s + 1, i)],
                                   self.key[("b", s + 1, i + 1)], self.key[("b", s, i + 1)],
                                   T_BOT))
            # webs
            for side in ("R", "L"):
                for l in range(self.nw):
                    self.quads.append((web(side, s, l), web(side, s + 1, l),
                                       web(side, s + 1, l + 1), web(side, s, l + 1), T_WEB))

        # end diaphragms
        def dia(s, i, l):
            if l == 0:
                return self.key[("d", s, self.iwr + i)]
            if l == self.nw:
                return self.key[("b", s, i)]
            if i == 0:
                return web("R", s, l)
            if i == nd:
                return web("L", s, l)
            return self.key[("p", s, i, l)]

        for s in (0, self.ns):
            for i in range(nd):
                for l in range(self.nw):
                    self.quads.append((dia(s, i, l), dia(s, i + 1, l),
                                       dia(s, i + 1, l + 1), dia(s, i, l + 1), T_DIA))

        # supports: (tag, [ux,uy,uz,rx,ry,rz])
        self.fixes = []
        for s in (0, self.ns):
            right = self.key[("b", s, 0)]
            left = self.key[("b", s, nd)]
            self.fixes.append((right, [1 if s == 0 else 0, 1, 1, 0, 0, 0]))
            self.fixes.append((left, [0, 0, 1, 0, 0, 0]))
        self.nnodes = len(self.coords)
        self.nfree = 6 * self.nnodes - sum(sum(f) for _, f in self.fixes)
        smid = self.ns // 2
        assert abs(self.xs[smid] - 20.0) < 1e-9
        self.load_nodes = [self.key[("d", smid, self.iwr)], self.key[("d", smid, self.iwl)]]

    def section_nodes(self, s):
        """tags of the cell/cantilever cross-section nodes at station s
        (no diaphragm interior nodes)"""
        t = [self.key[("d", s, j)] for j in range(len(self.yd))]
        t += [self.key[("b", s, i)] for i in range(self.nd + 1)]
        for side in ("R", "L"):
            t += [self.key[("w", side, s, l)] for l in range(1, self.nw)]
        return t


def build(m):
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    for t, (x, y, z) in m.coords.items():
        ops.node(t, x, y, z)
    for t, f in m.fixes:
        ops.fix(t, *f)
    sec = {}
    for th in (T_DECK, T_BOT, T_WEB, T_DIA):
        sec[th] = len(sec) + 1
        ops.section("ElasticMembranePlateSection", sec[th], E, NU, th, RHO)
    for e, (a, b, c, d, th) in enumerate(m.quads, start=1):
        ops.element("ShellMITC4", e, a, b, c, d, sec[th])


def total_mass_analytic(m):
    """rho * sum(area * t) over all quads (all quads are planar rectangles)."""
    M = 0.0
    for a, b, c, d, th in m.quads:
        p = [np.array(m.coords[n]) for n in (a, b, c, d)]
        area = 0.5 * np.linalg.norm(np.cross(p[2] - p[0], p[3] - p[1]))
        M += RHO * th * area
    return M


def classify(m, mode):
    """Least-squares rigid fit (uy, uz, rotation about x) of every station's
    cross-section; fractions of the squared (uy,uz) norm that are vertical,
    lateral, torsion and remainder (distortion/local), summed over stations;
    plus the number of half-waves of the dominant rigid component."""
    parts = np.zeros(4)
    ux2 = 0.0
    gen = []
    for s in range(m.ns + 1):
        tags = m.section_nodes(s)
        Y = np.array([m.coords[t][1] for t in tags])
        Z = np.array([m.coords[t][2] for t in tags])
        U = np.array([ops.nodeEigenvector(t, mode) for t in tags])
        uy, uz = U[:, 1], U[:, 2]
        ux2 += float(np.sum(U[:, 0] ** 2))
        yc, zc = Y.mean(), Z.mean()
        dy, dz = Y - yc, Z - zc
        a = uy.mean()
        b = uz.mean()
        th = float(np.sum(-dz * uy + dy * uz) / np.sum(dy ** 2 + dz ** 2))
        n = len(tags)
        lat = n * a * a
        ver = n * b * b
        tor = th * th * float(np.sum(dy ** 2 + dz ** 2))
        tot = float(np.sum(uy ** 2 + uz ** 2))
        parts += [ver, lat, tor, max(tot - ver - lat - tor, 0.0)]
        gen.append((b, a, th))
    frac = parts / parts.sum()
    names = ["vertical bending", "lateral", "torsion", "distortion/local"]
    k = int(np.argmax(frac))
    hw = ""
    if k < 3:
        g = np.array([q[k] for q in gen])
        g = g / np.max(np.abs(g))
        sig = g[np.abs(g) > 0.05]
        hw = 1 + int(np.sum(np.sign(sig[1:]) != np.sign(sig[:-1])))
    return names[k], frac, hw, ux2 / (ux2 + parts.sum())


def run(h):
    m = Mesh(h)
    out(f"\n==================== h = {h} ====================")
    out(f"n_s={m.ns}, cantilever parts={m.nc}, n_d={m.nd}, n_w={m.nw}")
    out(f"nodes={m.nnodes}, ShellMITC4 elements={len(m.quads)}, "
        f"restrained DOFs={6 * m.nnodes - m.nfree}, free DOFs={m.nfree}")
    Mtot = total_mass_analytic(m)
    out(f"total mass (rho*t*area) = {Mtot:.1f} kg")

    # ---------------- eigen ----------------
    build(m)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    t0 = time.time()
    lam = ops.eigen("-genBandArpack", 10)
    t1 = time.time()
    try:
        out(f"OpenSees systemSize = {ops.systemSize()}")
    except Exception as exc:  # noqa: BLE001
        out(f"systemSize not available: {exc}")
    out(f"eigen (-genBandArpack, 10 modes) took {t1 - t0:.1f} s")
    f = [math.sqrt(max(l, 0.0)) / (2 * math.pi) for l in lam]
    ref = OURS.get(h)
    out("\nmode  OpenSees f [Hz]   ours [Hz]   rel.diff (OS-ours)/ours   "
        "label (frac vert/lat/tors/dist, half-waves)   ours label")
    rows = []
    for i, fi in enumerate(f):
        lab, frac, hwv, uxf = classify(m, i + 1)
        fo = ref["f"][i] if ref else float("nan")
        rd = (fi - fo) / fo
        ol = ref["labels"][i] if ref and ref["labels"] else "-"
        out(f"{i + 1:4d}  {fi:14.4f}  {fo:10.4f}   {100 * rd:+9.3f} %      "
            f"{lab:17s} ({frac[0]:.2f}/{frac[1]:.2f}/{frac[2]:.2f}/{frac[3]:.2f}, n={hwv}, "
            f"ux-share {uxf:.2f})   {ol}")
        rows.append((i + 1, fi, fo, rd, lab))
    try:
        mp = ops.modalProperties("-unorm", "-return")
        out(f"modalProperties: total mass (x,y,z) = {mp['totalMass'][:3]} kg "
            f"(analytic rho*t*A = {Mtot:.1f})")
        out("participating mass ratios [%] per mode (MX, MY, MZ, RMX):")
        for i in range(10):
            out(f"  mode {i + 1:2d}: {mp['partiMassRatiosMX'][i]:6.2f} {mp['partiMassRatiosMY'][i]:6.2f} "
                f"{mp['partiMassRatiosMZ'][i]:6.2f} {mp['partiMassRatiosRMX'][i]:6.2f}")
    except Exception as exc:  # noqa: BLE001
        out(f"(modalProperties failed: {exc})")

    # ------- sensitivity: add the rotary inertia ShellMITC4 omits -------
    # ShellMITC4's mass is translational only (consistent N_i N_j rho*t, no
    # rotary terms).  Add rho*t^3/12 * (area/4) as nodal (lumped) rotary mass on
    # the two in-plane rotation axes of each (axis-aligned) element, to see how
    # much of the difference to our consistent rotary mass that explains.
    build(m)
    rot = {t: np.zeros(3) for t in m.coords}
    for a, b, c, d, th in m.quads:
        p = [np.array(m.coords[n]) for n in (a, b, c, d)]
        nrm = np.cross(p[2] - p[0], p[3] - p[1])
        area = 0.5 * np.linalg.norm(nrm)
        nrm = np.abs(nrm) / np.linalg.norm(nrm)
        Ir = RHO * th ** 3 / 12.0 * area / 4.0
        for n in (a, b, c, d):
            rot[n] += Ir * (1.0 - nrm)      # axis-aligned: diag(I - n n^T)
    for t, r in rot.items():
        ops.mass(t, 0.0, 0.0, 0.0, *r)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    lam2 = ops.eigen("-genBandArpack", 10)
    f2 = [math.sqrt(max(l, 0.0)) / (2 * math.pi) for l in lam2]
    out("with added lumped rotary inertia: f [Hz] / change vs plain ShellMITC4 / rel.diff vs ours")
    for i in range(10):
        fo = ref["f"][i] if ref else float("nan")
        out(f"  mode {i + 1:2d}: {f2[i]:9.4f}  {100 * (f2[i] - f[i]) / f[i]:+7.3f} %  "
            f"{100 * (f2[i] - fo) / fo:+7.3f} %")

    # ---------------- static ----------------
    build(m)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for t in m.load_nodes:
        ops.load(t, 0.0, 0.0, -P_TOTAL / 2, 0.0, 0.0, 0.0)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandSPD")
    ops.test("NormDispIncr", 1e-12, 5)
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    rc = ops.analyze(1)
    uz = [ops.nodeDisp(t, 3) for t in m.load_nodes]
    wm = -1000.0 * sum(uz) / 2
    ops.reactions()
    R = 0.0
    for t, _ in m.fixes:
        R += ops.nodeReaction(t, 3)
    out(f"\nstatic: analyze rc={rc}; web-top uz at x=20: right {-1000 * uz[0]:.4f} mm, "
        f"left {-1000 * uz[1]:.4f} mm (down); mean {wm:.4f} mm; sum of vertical reactions "
        f"{R:.1f} N")
    if ref and ref["w"]:
        out(f"ours {ref['w']:.2f} mm -> rel.diff (OS-ours)/ours = {100 * (wm - ref['w']) / ref['w']:+.3f} %")
    ops.wipe()
    return dict(f=f, f2=f2, w=wm, ndof=m.nfree, rows=rows)


if __name__ == "__main__":
    hs = [float(a) for a in sys.argv[1:]] or [0.8, 0.5]
    out(f"openseespy {importlib.metadata.version('openseespy')}")
    res = {}
    for h in hs:
        res[h] = run(h)
    if 0.8 in res and 0.5 in res:
        out("\n=== |rel.diff| h=0.8 -> h=0.5 ===")
        for i in range(10):
            a = abs(res[0.8]["rows"][i][3]) * 100
            b = abs(res[0.5]["rows"][i][3]) * 100
            out(f"mode {i + 1:2d}: {a:6.3f} % -> {b:6.3f} %  {'shrinks' if b < a else 'grows'}")
        out(f"OpenSees h=0.8 -> 0.5 frequency change per mode (%): " + ", ".join(
            f"{100 * (res[0.5]['f'][i] - res[0.8]['f'][i]) / res[0.8]['f'][i]:+.2f}" for i in range(10)))
        out(f"static mean deflection: h=0.8 {res[0.8]['w']:.4f} mm, h=0.5 {res[0.5]['w']:.4f} mm")
