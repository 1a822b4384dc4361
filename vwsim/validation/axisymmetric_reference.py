"""Independent axisymmetric reference for the relaxed vesicle energies (docs/validation.md).

Minimises the Canham-Helfrich bending energy E = (kappa/2) oint (2H)^2 dA at zero spontaneous
curvature over axisymmetric closed (genus 0) shapes at a fixed reduced volume
v = 6 sqrt(pi) V / A^(3/2): the spontaneous-curvature model of Seifert, Berndl & Lipowsky,
Phys. Rev. A 44, 1182 (1991) at C0 = 0. Nothing here uses vwsim.

Parametrisation. The generating curve is given by its tangent angle psi(s) as a function of
arc length s in [0, L], psi(0) = 0 at the north pole and psi(L) = pi at the south pole:

    psi(t) = pi t + sum_{k=1..N} a_k sin(k pi t),   t = s / L,
    x(s) = int_0^s cos psi,   z(s) = -int_0^s sin psi.

The sine series makes psi odd about both poles, so the surface is smooth there. The energy is
scale invariant, so L = 1 and only v is constrained. Principal curvatures c1 = psi'(s) (meridian)
and c2 = sin(psi) / x (parallel); dA = 2 pi x ds, so

    E / (8 pi kappa) = (1/8) int_0^L x (c1 + c2)^2 ds
                     = (1/8) int (x psi'^2 + sin^2 psi / x) ds + 1/2,

the 1/2 being the Gauss-Bonnet term (1/4) int psi' sin psi ds = (1/4)[-cos psi]_0^L = 1/2.
A = 2 pi int x ds, V = pi int x^2 sin psi ds; closure is x(L) = int_0^L cos psi ds = 0.

Quadrature. All integrals over t use M Gauss-Legendre nodes (no node sits on a pole); x at the
nodes comes from a spectral (Legendre) cumulative-integration matrix, so x is accurate to
rounding even at the node next to a pole (x ~ 2e-5 L at 256 nodes), where the ratio
sin(psi)/x -> psi'(pole) is then resolved directly, without a special case.

Mirror symmetry about the equator, psi(L - s) = pi - psi(s), keeps only even k; closure then
holds identically. The prolate branch is run with all modes (symmetry not imposed) and the
closure as an equality constraint; the oblate/discocyte branch with even modes only.

Minimiser: scipy.optimize SLSQP with analytic gradients of E, v and the closure, in the scaled
variables k a_k, and an inequality x / (t (1 - t)) >= 1e-3 that keeps the curve from crossing
the axis during the search.

Run: .venv/bin/python scripts/axisymmetric_reference.py   (20-60 s on a loaded 2-core machine;
--plot FILE.png draws the two reference profiles)
"""
from __future__ import annotations

import argparse
import functools
import math
import sys

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre as npleg
from scipy.integrate import quad
from scipy.optimize import brentq, minimize
from scipy.special import ellipeinc

# ----------------------------------------------------------------------------------------------
# quadrature

# The matrices are small (256-512 nodes by <= 64 modes): the products inside the minimiser go
# through einsum rather than BLAS, whose threads only contend on a loaded machine.


def _mv(A, x):
    return np.einsum("ij,j->i", A, x)


def _vm(x, A):
    return np.einsum("i,ij->j", x, A)


@functools.lru_cache(maxsize=None)
def _leggauss(m: int):
    # an m x m symmetric eigenproblem: computed once per m (the minimiser builds many models)
    y, w = npleg.leggauss(m)
    y.flags.writeable = w.flags.writeable = False
    return y, w


def gauss_legendre_01(m: int):
    """Gauss-Legendre nodes and weights on [0, 1]."""
    y, w = _leggauss(m)
    return 0.5 * (y + 1.0), 0.5 * w


@functools.lru_cache(maxsize=None)
def cumulative_matrix(m: int) -> np.ndarray:
    """Q with (Q f)_i = int_0^{t_i} f(t) dt for f sampled at the m Gauss-Legendre nodes on [0,1]
    (exact for polynomials of degree < m). Cached per m, read-only."""
    y, w = _leggauss(m)
    n = np.arange(m)
    P = npleg.legvander(y, m)            # P[i, n] = P_n(y_i), n = 0..m
    # Legendre coefficients c_n = (2n+1)/2 sum_j w_j P_n(y_j) f_j
    C = ((2 * n + 1) / 2.0)[:, None] * (P[:, :m].T * w[None, :])
    # int_{-1}^{y} P_n = (P_{n+1}(y) - P_{n-1}(y)) / (2n+1) for n >= 1, y + 1 for n = 0
    Ip = np.empty((m, m))
    Ip[:, 0] = y + 1.0
    for k in range(1, m):
        Ip[:, k] = (P[:, k + 1] - P[:, k - 1]) / (2 * k + 1)
    Q = 0.5 * (Ip @ C)                   # factor 1/2: dt = dy / 2
    Q.flags.writeable = False
    return Q


# ----------------------------------------------------------------------------------------------
# the shape model

X_FLOOR = 1e-3


@dataclass
class Model:
    modes: np.ndarray                    # the k of the sine modes used
    m: int = 0                           # quadrature nodes

    def __post_init__(self):
        self.modes = np.asarray(self.modes, dtype=float)
        if not self.m:
            self.m = max(256, 8 * int(self.modes.max()))
        self.t, self.w = gauss_legendre_01(self.m)
        self.Q = cumulative_matrix(self.m)
        kt = np.pi * np.outer(self.t, self.modes)
        self.S = np.sin(kt)                          # d psi / d a_k
        self.Sp = np.pi * self.modes * np.cos(kt)    # d psi' / d a_k

    # --- geometry at the nodes
    def fields(self, a):
        psi = np.pi * self.t + _mv(self.S, a)
        dpsi = np.pi + _mv(self.Sp, a)
        c, s = np.cos(psi), np.sin(psi)
        x = _mv(self.Q, c)
        return psi, dpsi, c, s, x

    def _area_volume(self, s, x):
        """A, V and v of the curve's surface of revolution (quadrature weights w)."""
        A = 2 * np.pi * self.w @ x
        V = np.pi * self.w @ (x * x * s)
        return A, V, 6 * math.sqrt(math.pi) * V / A**1.5

    def _bending(self, dpsi, s, x):
        """E / 8 pi kappa."""
        return self.w @ (x * dpsi**2 + s * s / x) / 8.0 + 0.5

    def measures(self, a):
        """A, V, v, E / 8 pi kappa, closure x(L), for L = 1."""
        psi, dpsi, c, s, x = self.fields(a)
        A, V, v = self._area_volume(s, x)
        return A, V, v, self._bending(dpsi, s, x), self.w @ c

    # --- objective and constraints with gradients
    # d x_i / d a_k = -(Q (sin psi * S_k))_i, so for any weight vector u,
    # u . dx/da = -(Q^T u) . (sin psi * S): matrix-vector products only
    def _dx(self, u, s):
        return -_vm(_vm(u, self.Q) * s, self.S)

    def energy(self, a):
        psi, dpsi, c, s, x = self.fields(a)
        w = self.w
        e = self._bending(dpsi, s, x)
        g = self._dx(w * (dpsi**2 - (s / x) ** 2), s) + _vm(w * 2 * x * dpsi, self.Sp) \
            + _vm(w * 2 * s * c / x, self.S)
        return e, g / 8.0

    def reduced_volume(self, a):
        psi, dpsi, c, s, x = self.fields(a)
        w = self.w
        A, V, v = self._area_volume(s, x)
        dA = 2 * np.pi * self._dx(w, s)
        dV = np.pi * (self._dx(w * 2 * x * s, s) + _vm(w * x * x * c, self.S))
        return v, v * (dV / V - 1.5 * dA / A)

    def x_floor(self, a):
        """x / (t (1 - t)) at every 4th node (-> x'(pole) = 1 at the poles), with its Jacobian:
        kept >= X_FLOOR by an inequality constraint so that SLSQP cannot step into
        self-crossing curves (x < 0), where sin^2(psi)/x turns negative."""
        psi, dpsi, c, s, x = self.fields(a)
        sel = slice(0, None, 4)
        scale = 1.0 / (self.t[sel] * (1.0 - self.t[sel]))
        jac = -np.einsum("ij,jk->ik", self.Q[sel], s[:, None] * self.S) * scale[:, None]
        return x[sel] * scale - X_FLOOR, jac

    def closure(self, a):
        psi = np.pi * self.t + _mv(self.S, a)
        return self.w @ np.cos(psi), -_vm(self.w * np.sin(psi), self.S)

    def embedded(self, a):
        """(x > 0 at every node, pole-to-pole distance z(0) - z(L) = int sin psi)."""
        psi, dpsi, c, s, x = self.fields(a)
        return bool((x > 0).all()), float(self.w @ s)

    # --- fitting a given tangent-angle function
    def fit(self, psi_of_t) -> np.ndarray:
        """Least-squares sine coefficients of psi(t) - pi t at the nodes."""
        r = psi_of_t(self.t) - np.pi * self.t
        sw = np.sqrt(self.w)
        a, *_ = np.linalg.lstsq(self.S * sw[:, None], r * sw, rcond=None)
        return a

    def profile(self, a, n=400):
        """(x, z) of the generating curve on a uniform t grid, for plotting (L = 1)."""
        tt = np.linspace(0.0, 1.0, n)
        from scipy.integrate import cumulative_trapezoid
        psi = np.pi * tt + np.sin(np.pi * np.outer(tt, self.modes)) @ a
        tf = np.linspace(0.0, 1.0, 20 * n)
        psif = np.pi * tf + np.sin(np.pi * np.outer(tf, self.modes)) @ a
        x = cumulative_trapezoid(np.cos(psif), tf, initial=0.0)
        z = -cumulative_trapezoid(np.sin(psif), tf, initial=0.0)
        return np.interp(tt, tf, x), np.interp(tt, tf, z), psi


def modes_for(n: int, mirror: bool) -> np.ndarray:
    return np.arange(2, 2 * n + 1, 2) if mirror else np.arange(1, n + 1)


# ----------------------------------------------------------------------------------------------
# spheroids (starting shapes, and the independent check of the energy functional)


def spheroid_psi(a: float, c: float):
    """Tangent angle as a function of normalised arc length t for the spheroid
    x = a sin(theta), z = c cos(theta) (a: equatorial, c: polar semi-axis). The arc length is
    s(theta) = a E(theta | 1 - c^2/a^2) (incomplete elliptic integral of the second kind),
    inverted by Newton's method, so psi(t) is exact to rounding."""
    mpar = 1.0 - (c / a) ** 2
    s_of = lambda th: a * ellipeinc(th, mpar)
    total = 2 * s_of(np.pi / 2)

    def psi(tt):
        target = np.asarray(tt, dtype=float) * total
        th = np.pi * np.asarray(tt, dtype=float)
        for _ in range(60):
            d = np.hypot(a * np.cos(th), c * np.sin(th))
            step = (s_of(th) - target) / d
            th = np.clip(th - step, 0.0, np.pi)
            if np.max(np.abs(step)) < 1e-15:
                break
        return np.arctan2(c * np.sin(th), a * np.cos(th))
    return psi


def spheroid_area(a: float, c: float) -> float:
    f = lambda th: 2 * np.pi * a * np.sin(th) * math.hypot(a * math.cos(th), c * math.sin(th))
    return quad(f, 0.0, math.pi, epsabs=0.0, epsrel=1e-13, limit=200)[0]


def spheroid_reduced_volume(a: float, c: float) -> float:
    V = 4.0 / 3.0 * math.pi * a * a * c
    return 6 * math.sqrt(math.pi) * V / spheroid_area(a, c) ** 1.5


def spheroid_energy(a: float, c: float) -> float:
    """E / 8 pi kappa of the exact spheroid by scipy quad in the polar angle (independent of
    the series machinery): c_meridian = a c / D^3, c_parallel = c / (a D),
    D = sqrt(a^2 cos^2 + c^2 sin^2), dA = 2 pi a sin(theta) D dtheta."""
    def f(th):
        D = math.hypot(a * math.cos(th), c * math.sin(th))
        H2 = a * c / D**3 + c / (a * D)
        return a * math.sin(th) * D * H2 * H2
    return quad(f, 0.0, math.pi, epsabs=0.0, epsrel=1e-13, limit=200)[0] / 8.0


def spheroid_ratio_for(v: float, prolate: bool) -> float:
    """Axis ratio c/a (> 1 prolate, < 1 oblate) of the spheroid with reduced volume v."""
    if prolate:
        return brentq(lambda r: spheroid_reduced_volume(1.0, r) - v, 1.0 + 1e-9, 50.0, xtol=1e-14)
    return brentq(lambda r: spheroid_reduced_volume(1.0, r) - v, 1e-3, 1.0 - 1e-9, xtol=1e-14)


# ----------------------------------------------------------------------------------------------
# minimisation


@dataclass
class Result:
    v: float
    energy: float
    closure: float
    x_positive: bool
    pole_gap: float
    coeffs: np.ndarray
    model: Model
    success: bool
    message: str


def minimise(v: float, n: int, mirror: bool, a0=None, start=None, m: int = 0,
             maxiter: int = 500, ftol: float = 1e-15) -> Result:
    """Minimum of E / 8 pi kappa at reduced volume v over n sine modes (even ones only if
    mirror). Start from coefficients a0 (padded/truncated by mode number) or from a spheroid
    of the same reduced volume (start='prolate' or 'oblate')."""
    model = Model(modes_for(n, mirror), m)
    if a0 is not None:
        a_init = np.zeros(len(model.modes))
        k_old = np.asarray(a0[0], dtype=float)
        for k, val in zip(k_old, a0[1]):
            j = np.nonzero(model.modes == k)[0]
            if len(j):
                a_init[j[0]] = val
    else:
        r = spheroid_ratio_for(v, prolate=(start != "oblate"))
        a_init = model.fit(spheroid_psi(1.0, r))
    # optimise b_k = k a_k: the bending energy grows like sum k^2 a_k^2, so in b its Hessian is
    # near the identity, which is what SLSQP's first quasi-Newton steps assume
    k = model.modes
    wrap = lambda f: (lambda b: f(b / k)[0])
    wrapj = lambda f: (lambda b: np.atleast_2d(f(b / k)[1]) / k)
    vol = lambda a: (model.reduced_volume(a)[0] - v, model.reduced_volume(a)[1])
    cons = [{"type": "eq", "fun": wrap(vol), "jac": wrapj(vol)}]
    if not mirror:
        cons.append({"type": "eq", "fun": wrap(model.closure), "jac": wrapj(model.closure)})
    cons.append({"type": "ineq", "fun": wrap(model.x_floor), "jac": wrapj(model.x_floor)})

    def objective(b):
        e, g = model.energy(b / k)
        return e, g / k

    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):   # wild trial steps
        res = minimize(objective, a_init * k, jac=True, method="SLSQP",
                       constraints=cons, options={"maxiter": maxiter, "ftol": ftol})
    res.x = res.x / k
    A, V, vv, e, clo = model.measures(res.x)
    return Result(vv, e, clo, *model.embedded(res.x), res.x, model, bool(res.success),
                  str(res.message))


def branch(v: float, mirror: bool, start: str, ns=(4, 6, 8, 12, 16, 24, 32)):
    """Minimise at increasing mode counts, each started from the previous optimum."""
    out, prev = [], None
    for n in ns:
        r = minimise(v, n, mirror, a0=prev, start=start)
        out.append((n, r))
        prev = (r.model.modes, r.coeffs)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer mode counts")
    ap.add_argument("--plot", default="", help="write the reference profiles to this PNG")
    ap.add_argument("--prolate-v", type=float, default=0.7003,
                    help="also at this v (the relaxed 2,562-vertex prolate of docs/validation.md)")
    ap.add_argument("--oblate-v", type=float, default=0.6505,
                    help="also at this v (the relaxed 2,562-vertex discocyte)")
    args = ap.parse_args(argv)
    ns = (4, 8, 16) if args.quick else (4, 6, 8, 12, 16, 24, 32)

    # checks
    sph = Model(modes_for(8, False))
    print(f"sphere (all a_k = 0): E/8pi kappa = {sph.measures(np.zeros(8))[3]:.12f}, "
          f"v = {sph.measures(np.zeros(8))[2]:.12f}")
    for r in (2.0, 0.5):
        mdl = Model(modes_for(48, False), 1024)
        a = mdl.fit(spheroid_psi(1.0, r))
        A, V, vv, e, clo = mdl.measures(a)
        print(f"spheroid c/a = {r}: series E/8pi kappa = {e:.8f}, quad {spheroid_energy(1.0, r):.8f};"
              f" v series {vv:.8f}, exact {spheroid_reduced_volume(1.0, r):.8f}")

    cases = [("prolate", 0.70, False), ("prolate", args.prolate_v, False),
             ("oblate", 0.65, True), ("oblate", args.oblate_v, True)]
    final = {}
    for start, v, mirror in cases:
        r_sph = spheroid_ratio_for(v, prolate=(start == "prolate"))
        print(f"\n{start} branch, v = {v} ({'mirror-symmetric, even modes' if mirror else 'all modes, closure constrained'});"  # noqa: E501 (one report line)
              f" spheroid of the same v: c/a = {r_sph:.6f}, E/8pi kappa = {spheroid_energy(1.0, r_sph):.6f}")
        print("  modes   E/8pi kappa        v              closure   x > 0   pole gap   converged")
        for n, r in branch(v, mirror, start, ns):
            print(f"  {n:5d}   {r.energy:.10f}   {r.v:.10f}   {r.closure:+.1e}   {str(r.x_positive):5s}"
                  f"   {r.pole_gap:.4f}     {r.success}")
        final[(start, v)] = r
    print("\nquadrature check (highest mode count, nodes doubled and quadrupled):")
    for (start, v), r in final.items():
        es = []
        for fac in (2, 4):
            mdl = Model(r.model.modes, fac * r.model.m)
            es.append(mdl.measures(r.coeffs)[3])
        print(f"  {start:8s} v = {v:<7}  m = {r.model.m}: {r.energy:.12f}; "
              f"2m: {es[0]:.12f}; 4m: {es[1]:.12f}")

    # where the two branches cross (the prolate-oblate transition of the C0 = 0 model)
    def gap(v):
        p = minimise(v, 16, False, start="prolate").energy
        o = minimise(v, 16, True, start="oblate").energy
        return p - o
    v_po = brentq(gap, 0.63, 0.68, xtol=1e-6)
    e_po = minimise(v_po, 16, True, start="oblate").energy
    print(f"\nprolate and oblate branches cross at v = {v_po:.4f}, E/8pi kappa = {e_po:.4f}")
    odd = final[("prolate", 0.70)]
    kodd = odd.model.modes % 2 == 1
    print(f"prolate v = 0.7: largest odd-mode coefficient {np.abs(odd.coeffs[kodd]).max():.1e} "
          "(up-down symmetric although not imposed)")
    mdl = Model(modes_for(16, False))
    a = mdl.fit(spheroid_psi(1.0, spheroid_ratio_for(0.7, prolate=True)))
    ko = mdl.modes % 2 == 1
    a[ko] += 0.05 * np.random.default_rng(1).standard_normal(ko.sum())
    r = minimise(0.7, 16, False, a0=(mdl.modes, a))
    print(f"  from an up-down asymmetric start (odd modes kicked by 0.05): E/8pi kappa = "
          f"{r.energy:.10f}, largest odd-mode coefficient {np.abs(r.coeffs[ko]).max():.1e}")

    print("\nreference E / 8 pi kappa (highest mode count):")
    for (start, v), r in final.items():
        print(f"  {start:8s} v = {v:<7}  {r.energy:.6f}")

    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axs = plt.subplots(1, 2, figsize=(8, 4))
        for ax, key in zip(axs, [("prolate", 0.70), ("oblate", 0.65)]):
            r = final[key]
            x, z, _ = r.model.profile(r.coeffs)
            ax.plot(x, z, "k-")
            ax.plot(-x, z, "k-")
            ax.set_aspect("equal")
            ax.set_title(f"{key[0]}, v = {key[1]}: E/8$\\pi\\kappa$ = {r.energy:.4f}")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=100)
    return 0


if __name__ == "__main__":
    sys.exit(main())
