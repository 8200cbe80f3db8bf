#!/usr/bin/env python3
"""Derives the polynomial coefficients of the accurate kernel's log2 and exp2
(src/prefilter/accurate/power.rs) and of the pyramid's atan (src/numeric/fast.rs):
near-minimax fits by Lawson's iteratively reweighted least squares on a
dense Chebyshev grid, checked against mpmath (log2 and exp2 in f32 Horner
arithmetic). Run: python3 scripts/fit_pow.py
"""
import numpy as np
import mpmath as mp

mp.mp.dps = 40


def lawson(f, lo, hi, degree, iters=400):
    """Coefficients c[0..degree] minimising max |sum c_k x^k / f(x) - 1|."""
    n = 4000
    x = (lo + hi) / 2 + (hi - lo) / 2 * np.cos(np.pi * (np.arange(n) + 0.5) / n)
    fx = np.array([float(f(mp.mpf(v))) for v in x])
    a = np.vander(x, degree + 1, increasing=True) / fx[:, None]
    w = np.ones(n) / n
    for _ in range(iters):
        sw = np.sqrt(w)
        c, *_ = np.linalg.lstsq(a * sw[:, None], np.ones(n) * sw, rcond=None)
        err = np.abs(a @ c - 1)
        w = w * err
        w /= w.sum()
    return c


def horner32(c, x):
    acc = np.float32(c[-1])
    for k in reversed(c[:-1]):
        acc = np.float32(np.float64(acc) * np.float64(x) + np.float64(k))  # fused
    return acc


def check(name, f, c, lo, hi):
    c32 = [np.float32(v) for v in c]
    worst = 0.0
    for v in np.linspace(lo, hi, 20001, dtype=np.float32):
        if v == 0:
            continue
        got = float(horner32(c32, v))
        want = float(f(mp.mpf(float(v))))
        worst = max(worst, abs(got / want - 1))
    print(f"{name}: degree {len(c) - 1}, worst relative error in f32 {worst:.2e}")
    for k, v in enumerate(c32):
        print(f"    {k}: {float(v)!r}")


def fit_atan(degree):
    """atan(x) = x P(x^2) on [0, 1], absolute error in radians, f64."""
    n = 4000
    x = 0.5 + 0.5 * np.cos(np.pi * (np.arange(n) + 0.5) / n)
    fx = np.array([float(mp.atan(mp.mpf(v))) for v in x])
    a = np.vander(x * x, degree + 1, increasing=True) * x[:, None]
    w = np.ones(n) / n
    for _ in range(300):
        sw = np.sqrt(w)
        c, *_ = np.linalg.lstsq(a * sw[:, None], fx * sw, rcond=None)
        err = np.abs(a @ c - fx)
        w = w * err
        w /= w.sum()
    worst = 0.0
    for v in np.linspace(0.0, 1.0, 20001):
        p = 0.0
        for k in reversed(c):
            p = p * v * v + k
        worst = max(worst, abs(p * v - float(mp.atan(mp.mpf(v)))))
    print(f"atan(x) = x P(x^2): degree {degree} in x^2, worst error {worst:.2e} rad")
    for k, v in enumerate(c):
        print(f"    x^{2 * k + 1}: {v!r}")


# log2(1 + x) = x P(x) for 1 + x in [sqrt(1/2), sqrt(2)).
lo, hi = 2 ** -0.5 - 1, 2 ** 0.5 - 1
g = lambda x: mp.log(1 + x, 2) / x if x != 0 else 1 / mp.log(2)
for degree in (8, 9):
    check("log2(1+x)/x", g, lawson(g, lo, hi, degree), lo, hi)

# 2^f for f in [-1/2, 1/2].
e = lambda x: mp.power(2, x)
for degree in (5, 6):
    check("2^f", e, lawson(e, -0.5, 0.5, degree), -0.5, 0.5)

# atan on [0, 1]; atan2 reduces to it by octant.
for degree in (8, 9, 10):
    fit_atan(degree)
