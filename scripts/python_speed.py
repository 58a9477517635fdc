"""robopt from Python, timed on this machine in one invocation.

1. SciPy's differential_evolution (rand1bin, NP 40, 50 generations, F 0.8,
   CR 0.5, no polish, vectorized) on paper:cubic-i, over two costs: robopt's
   (``problem.cost``) and the numpy peer's (scripts/peer_scipy.py, the cost
   a Python user would write). Rounds alternate peer, robopt, robopt.run (the
   package's own DE at the same budget). Medians of the optimisation's wall
   time and the ratio.
2. The per-call overhead of ``problem.cost`` at P = 1 and P = 40 designs (one
   thread): the call's median time against the kernel's for the same designs,
   one call over them repeated to 4000 rows divided by the repeats (where the
   call's own cost is spread over 4000 designs).

    scripts/python_speed.sh [ROUNDS]     (default 5)

Prints a table and one JSON line with every figure.
"""

import importlib.util
import json
import pathlib
import statistics
import sys
import time

import numpy as np
from scipy.optimize import differential_evolution

import robopt

ROOT = pathlib.Path(__file__).resolve().parents[1]
rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 5

spec = importlib.util.spec_from_file_location("peer_scipy", ROOT / "scripts" / "peer_scipy.py")
peer = importlib.util.module_from_spec(spec)
spec.loader.exec_module(peer)

problem = robopt.Problem.from_task("paper:cubic-i")
# The peer's own settings (scripts/peer_scipy.py), for both costs.
DE = dict(strategy="rand1bin", popsize=10, maxiter=50, mutation=0.8, recombination=0.5, polish=False, tol=0,
          atol=0, init="random", vectorized=True, updating="deferred")


def scipy_over_robopt(seed):
    started = time.perf_counter()
    found = differential_evolution(lambda x: problem.cost(x.T, seed=1), bounds=problem.bounds, seed=seed, **DE)
    return time.perf_counter() - started, float(found.fun)


def scipy_over_peer(seed):
    rng = np.random.default_rng(seed)
    noise = peer.ar1(rng)
    cost = lambda x: peer.robust_cost(x, noise)  # noqa: E731
    started = time.perf_counter()
    found = differential_evolution(cost, bounds=peer.BOUNDS, seed=seed, **DE)
    return time.perf_counter() - started, float(found.fun)


def robopt_run(seed):
    started = time.perf_counter()
    result = robopt.run(problem, seed=seed, nof=40 * 51)
    return time.perf_counter() - started, result.best_cost


sides = {"scipy+peer": scipy_over_peer, "scipy+robopt": scipy_over_robopt, "robopt.run": robopt_run}
times = {name: [] for name in sides}
costs = {name: [] for name in sides}
for r in range(rounds):
    for name, side in sides.items():
        wall, best = side(1 + r)
        times[name].append(wall)
        costs[name].append(best)

median = statistics.median
b = problem.bounds
rng = np.random.default_rng(5)
designs = {p: rng.uniform(b[:, 0], b[:, 1], size=(p, 4)) for p in (1, 40)}
problem.cost(designs[40], workers=1)  # warm: the cost models are kept between calls


def timed(x, repeats):
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        problem.cost(x, workers=1)
        samples.append(time.perf_counter() - started)
    return median(samples)


# The kernel's time for the same P designs: one call over them repeated to
# 4000 rows, divided by the repeats (the call's own cost spread thin).
kernel = {p: timed(np.tile(designs[p], (4000 // p, 1)), 5) / (4000 // p) for p in (1, 40)}
calls = {p: timed(designs[p], 201 if p == 1 else 51) for p in (1, 40)}
# A call with nothing to simulate (designs outside the bounds): the path
# from Python to the kernel and back alone.
empty = {p: timed(np.full((p, 4), 10.0), 501) for p in (1, 40)}
figures = {
    "rounds": rounds,
    "median_wall_s": {k: median(v) for k, v in times.items()},
    "median_best_cost_m": {k: median(v) for k, v in costs.items()},
    "speedup_scipy_robopt_over_peer": median(times["scipy+peer"]) / median(times["scipy+robopt"]),
    "kernel_us": {str(p): t * 1e6 for p, t in kernel.items()},
    "call_us": {str(p): t * 1e6 for p, t in calls.items()},
    "overhead_us": {str(p): (calls[p] - kernel[p]) * 1e6 for p in calls},
    "infeasible_call_us": {str(p): t * 1e6 for p, t in empty.items()},
}
print(f"SciPy DE on paper:cubic-i, NP 40 x 51, medians of {rounds} alternated rounds (the optimisation's wall time):")
for name in sides:
    print(f"  {name:13s} {figures['median_wall_s'][name]:8.3f} s   best {figures['median_best_cost_m'][name]:.4e} m")
print(f"  SciPy over robopt's cost is {figures['speedup_scipy_robopt_over_peer']:.1f}x SciPy over the numpy peer")
print("problem.cost on one thread (medians): a call against the kernel's time for the same designs")
for p in (1, 40):
    print(f"  P = {p:2d}: {calls[p] * 1e6:8.1f} us a call, kernel {kernel[p] * 1e6:8.1f} us, "
          f"overhead {figures['overhead_us'][str(p)]:6.1f} us ({figures['overhead_us'][str(p)] / (calls[p] * 1e6) * 100:.0f} %); "
          f"a call of {p} infeasible designs (nothing simulated) {empty[p] * 1e6:.1f} us")
print(json.dumps(figures))
