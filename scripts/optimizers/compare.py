"""robopt's optimizers beside pycma and pygmo on the same benchmark.

Usage: compare.py ROBOPT_JSON SEEDS  (see compare.sh). The functions, the
box, the budget and the initial population sizes are robopt's (see
coordinator/src/optimizer/benchmark.rs); each reference runs with its own
bound handling: pycma its default BoundTransform, pygmo re-draws an
out-of-bounds component uniformly. robopt: CMA-ES re-samples then projects,
DE and jDE put the component midway to the bound.
"""
import json
import math
import sys

import cma
import numpy as np
import pygmo as pg

LO, HI = -5.0, 5.0


def shift(x):
    return np.asarray(x, dtype=float) - (1.0 + 0.1 * np.arange(len(x)))


def sphere(x):
    return float(np.sum(shift(x) ** 2))


def ellipsoid(x):
    n = max(len(x), 2) - 1
    v = shift(x)
    return float(np.sum(10.0 ** (6.0 * np.arange(len(x)) / n) * v * v))


def rosenbrock(x):
    x = np.asarray(x, dtype=float)
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


def rastrigin(x):
    v = shift(x)
    return float(np.sum(v * v - 10.0 * np.cos(2.0 * math.pi * v) + 10.0))


FUNCTIONS = {"sphere": sphere, "ellipsoid": ellipsoid, "rosenbrock": rosenbrock, "rastrigin": rastrigin}


def pycma_ipop(f, n, budget, seed):
    """IPOP-CMA-ES as robopt runs it: lambda uniform draws, the first mean
    the best of them, sigma0 0.3 of the range, lambda doubled per restart
    (at most 9), a restart's mean drawn uniformly; the budget exact."""
    rng = np.random.default_rng(seed)
    lam = 4 + int(3 * math.log(n))
    xs = rng.uniform(LO, HI, (lam, n))
    values = [f(x) for x in xs]
    evals, best = lam, min(values)
    x0 = xs[int(np.argmin(values))]
    restarts = 0
    while evals < budget:
        options = {
            "bounds": [LO, HI], "popsize": lam, "seed": 1000 * seed + restarts + 1,
            "verbose": -9, "tolfun": 1e-12, "tolx": 1e-12 * (HI - LO),
            "maxfevals": budget - evals,
        }
        es = cma.CMAEvolutionStrategy(list(x0), 0.3 * (HI - LO), options)
        while not es.stop() and evals < budget:
            xs = es.ask()
            left = budget - evals
            values = [f(x) for x in xs[:left]]
            evals += len(values)
            best = min(best, min(values))
            if len(values) < len(xs):
                break
            es.tell(xs, values)
        if restarts == 9:
            break
        restarts += 1
        lam *= 2
        x0 = rng.uniform(LO, HI, n)
    return best


class Problem:
    def __init__(self, f, n):
        self.f, self.n = f, n

    def fitness(self, x):
        return [self.f(x)]

    def get_bounds(self):
        return ([LO] * self.n, [HI] * self.n)


def pygmo_run(algorithm, f, n, budget, seed, population):
    generations = (budget - population) // population
    prob = pg.problem(Problem(f, n))
    pop = pg.population(prob, size=population, seed=seed)
    algo = pg.algorithm(algorithm(generations, seed))
    pop = algo.evolve(pop)
    return float(pop.champion_f[0])


def jde(generations, seed):
    return pg.sade(gen=generations, variant=7, variant_adptv=1, ftol=0.0, xtol=0.0, seed=seed)


def de(generations, seed):
    return pg.de(gen=generations, F=0.8, CR=0.5, variant=7, ftol=0.0, xtol=0.0, seed=seed)


def quartiles(values):
    q = np.quantile(np.asarray(values), [0.25, 0.5, 0.75])
    return q[1], q[0], q[2]


def main():
    rows = json.load(open(sys.argv[1]))["optimizer_benchmark"]
    seeds = int(sys.argv[2])
    ours = {(r["optimizer"], r["function"], r["dimension"]): (r["median"], r["q25"], r["q75"]) for r in rows}
    print(f"best value after 10 000 n evaluations in [-5, 5]^n, median [q25, q75] over seeds 1..{seeds}")
    print(f"{'function':<11} {'n':>2}  {'pair':<24} {'robopt':>30}  {'reference':>30}")
    for n in (4, 10):
        budget = 10_000 * n
        for name, f in FUNCTIONS.items():
            pairs = [
                ("cmaes", "pycma IPOP", lambda s: pycma_ipop(f, n, budget, s)),
                ("jde", "pygmo sade (jDE)", lambda s: pygmo_run(jde, f, n, budget, s, 40)),
                ("de", "pygmo de rand/1/bin", lambda s: pygmo_run(de, f, n, budget, s, 40)),
            ]
            for ours_name, reference, run in pairs:
                theirs = quartiles([run(s) for s in range(1, seeds + 1)])
                mine = ours[(ours_name, name, n)]
                fmt = lambda q: f"{q[0]:.2e} [{q[1]:.1e}, {q[2]:.1e}]"
                print(f"{name:<11} {n:>2}  {ours_name + ' / ' + reference:<24} {fmt(mine):>30}  {fmt(theirs):>30}")


if __name__ == "__main__":
    main()
