"""The peer a Python user would write: SciPy's differential_evolution
(rand1bin, NP 40, 50 generations, F 0.8, CR 0.5, no polish) over a
numpy-vectorised implementation of robopt's robust cost (docs/model.md §2) on
paper:cubic-i: L8 corners of ±tolerance, AR(1) torque disturbance with
common random numbers, explicit Euler at dt = 1 ms.

The whole population is costed at once (vectorized=True): arrays of shape
(8 corners, NP) advance together through the time loop. Unreachable designs
cost +inf (SciPy has no Deb rules). The disturbance is drawn with numpy's
generator, so the costs are comparable with robopt's, not bit-equal.

Prints one JSON line: wall time, best cost, best design, evaluations.
"""

import json
import sys
import time

import numpy as np
from scipy.optimize import differential_evolution

G, B1, B2, DT, PHI = 9.81, 2.0, 3.5, 0.001, 0.8
SIGMA = np.array([0.01, 0.01])
TOL = np.array([1e-4, 1e-4, 1e-3, 1e-3])
START, DEST, TG = np.array([0.45, 0.15]), np.array([0.15, 0.45]), 1.0
BOUNDS = [(0.2, 0.6), (0.2, 0.6), (1.0, 5.0), (1.0, 5.0)]
L8 = np.array([[1, 1, 1, 1, 1, 1, 1], [1, 1, 1, 2, 2, 2, 2], [1, 2, 2, 1, 1, 2, 2], [1, 2, 2, 2, 2, 1, 1],
               [2, 1, 2, 1, 2, 1, 2], [2, 1, 2, 2, 1, 2, 1], [2, 2, 1, 1, 2, 2, 1], [2, 2, 1, 2, 1, 1, 2]])
LEVELS = np.where(L8[:, [0, 1, 3, 6]] == 1, -1.0, 1.0)  # (8, 4): columns 1, 2, 4, 7
N = int(round(TG / DT))


def ar1(rng):
    """(8 corners, N steps, 2 joints) AR(1) realisations."""
    z = rng.standard_normal((8, N, 2))
    n = np.empty_like(z)
    n[:, 0] = SIGMA * z[:, 0]
    for k in range(1, N):
        n[:, k] = PHI * n[:, k - 1] + SIGMA * np.sqrt(1 - PHI**2) * z[:, k]
    return n


def ik(l1, l2, p):
    r2 = p[0] ** 2 + p[1] ** 2
    d = (r2 - l1**2 - l2**2) / (2 * l1 * l2)
    ok = (np.abs(d) <= 1)
    t2 = np.arccos(np.clip(d, -1, 1))
    t1 = np.arctan2(p[1], p[0]) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    return t1, t2, ok


def terms(l1, l2, m1, m2, q1, q2):
    c2, s2 = np.cos(q2), np.sin(q2)
    a = m1 * l1**2 / 3 + m2 * l1**2 + m2 * l2**2 / 3
    m11 = a + m2 * l1 * l2 * c2
    m12 = m2 * l2**2 / 3 + m2 * l1 * l2 * c2 / 2
    m22 = m2 * l2**2 / 3
    h = m2 * l1 * l2 * s2 / 2
    g2 = m2 * G * l2 * np.cos(q1 + q2) / 2
    g1 = (m1 / 2 + m2) * G * l1 * np.cos(q1) + g2
    return m11, m12, m22, h, g1, g2


def robust_cost(x, noise):
    """x: (4, P) designs -> (P,) mean corner errors."""
    l1, l2, m1, m2 = x
    qs1, qs2, ok_s = ik(l1, l2, START)
    qf1, qf2, ok_f = ik(l1, l2, DEST)
    # Commanded torque along the cubic, for every candidate and step: (N, P).
    s = (np.arange(N) * DT / TG)[:, None]
    r, dr, ddr = 3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / TG, (6 - 12 * s) / TG**2
    q1, q2 = qs1 + (qf1 - qs1) * r, qs2 + (qf2 - qs2) * r
    v1, v2 = (qf1 - qs1) * dr, (qf2 - qs2) * dr
    a1, a2 = (qf1 - qs1) * ddr, (qf2 - qs2) * ddr
    m11, m12, m22, h, g1, g2 = terms(l1, l2, m1, m2, q1, q2)
    tau1 = m11 * a1 + m12 * a2 - 2 * h * v1 * v2 - h * v2**2 + g1 + B1 * v1
    tau2 = m12 * a1 + m22 * a2 + h * v1**2 + g2 + B2 * v2
    # Corners: (8, P).
    c = x[None, :, :] + LEVELS.T[None, :, :].transpose(2, 1, 0)[:, :, :1] * 0  # shape helper
    cl = [x[i][None, :] + LEVELS[:, i][:, None] * TOL[i] for i in range(4)]
    cl1, cl2, cm1, cm2 = cl
    p1 = np.broadcast_to(qs1, cl1.shape).copy()
    p2 = np.broadcast_to(qs2, cl1.shape).copy()
    w1 = np.zeros_like(p1)
    w2 = np.zeros_like(p1)
    for k in range(N):
        m11, m12, m22, h, g1, g2 = terms(cl1, cl2, cm1, cm2, p1, p2)
        b1 = tau1[k] + noise[:, k, 0:1] - (-2 * h * w1 * w2 - h * w2**2 + g1 + B1 * w1)
        b2 = tau2[k] + noise[:, k, 1:2] - (h * w1**2 + g2 + B2 * w2)
        det = m11 * m22 - m12 * m12
        acc1 = (m22 * b1 - m12 * b2) / det
        acc2 = (m11 * b2 - m12 * b1) / det
        p1, p2 = p1 + DT * w1, p2 + DT * w2
        w1, w2 = w1 + DT * acc1, w2 + DT * acc2
    x_end = cl1 * np.cos(p1) + cl2 * np.cos(p1 + p2)
    y_end = cl1 * np.sin(p1) + cl2 * np.sin(p1 + p2)
    err = np.hypot(x_end - DEST[0], y_end - DEST[1]).mean(axis=0)
    return np.where(ok_s & ok_f, err, np.inf)


def main():
    seed = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    noise = ar1(np.random.default_rng(seed))
    calls = {"n": 0}

    def cost(x):
        x = np.atleast_2d(np.asarray(x).T).T if np.ndim(x) == 1 else x
        calls["n"] += x.shape[1]
        return robust_cost(x, noise)

    started = time.perf_counter()
    result = differential_evolution(
        cost, BOUNDS, strategy="rand1bin", popsize=10, maxiter=50, mutation=0.8, recombination=0.5,
        polish=False, seed=seed, tol=0, atol=0, init="random", vectorized=True, updating="deferred",
    )
    wall = time.perf_counter() - started
    print(json.dumps({"wall_s": wall, "best_cost_m": float(result.fun), "best_design": list(map(float, result.x)),
                      "nof": calls["n"], "numpy": np.__version__, "scipy": __import__("scipy").__version__}))


if __name__ == "__main__":
    main()
