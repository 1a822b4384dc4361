"""Reproduce the coefficients of vwsim.physics.bending.ATAN_SMALL_COEFFS and their error.

Usage:

    .venv/bin/python scripts/fit_atan.py

atan(t) = t + t u P(u), u = t^2, for |t| <= 1/4: P is the degree-7 Chebyshev interpolant on
u in [0, 1/16] of g(u) = (atan(t) - t) / (t u) = sum_{k>=1} (-1)^k u^(k-1) / (2k + 1).
g is summed from that series (40 terms, far below round-off for u <= 1/16), not from
np.arctan, whose cancellation for small t would spoil the fit. Prints the coefficients, the
largest relative error of t + t u P(u) against long-double arctan on 200,000 points, and
whether they are the ones the module holds.
"""
import numpy as np
from numpy.polynomial import Chebyshev, Polynomial

from vwsim.physics.bending import ATAN_SMALL_COEFFS, HALF_ANGLE_T_MAX

DEGREE = 7


def g(u):
    u = np.asarray(u, dtype=np.float64)
    s = np.zeros_like(u)
    for k in range(40, 0, -1):
        s = s * u + (-1.0) ** k / (2 * k + 1)
    return s


def main():
    u_max = HALF_ANGLE_T_MAX ** 2
    coef = Chebyshev.interpolate(g, DEGREE, domain=[0.0, u_max]).convert(kind=Polynomial).coef
    t = np.linspace(0.0, HALF_ANGLE_T_MAX, 200_001)[1:]
    u = t * t
    p = np.zeros_like(u)
    for c in coef[::-1]:
        p = p * u + c
    approx = (t + t * u * p).astype(np.longdouble)
    reference = np.arctan(t.astype(np.longdouble))
    error = float(np.max(np.abs(approx - reference) / reference))
    print("coefficients (u^0 .. u^7):", ", ".join(repr(float(c)) for c in coef))
    print(f"max relative error on (0, {HALF_ANGLE_T_MAX}]: {error:.3g}")
    same = tuple(float(c) for c in coef) == ATAN_SMALL_COEFFS
    print("the module's ATAN_SMALL_COEFFS:", "identical" if same else "DIFFERENT")


if __name__ == "__main__":
    main()
