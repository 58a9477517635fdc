"""SciPy's differential_evolution over robopt's robust cost, vectorized.

SciPy hands the whole population to the cost at once (vectorized=True: an
array (D, S)); robopt costs it on every core without the GIL. Infeasible
designs (a task point out of reach) cost inf, which SciPy's selection drops.
The study's settings: rand1bin, NP 40, F 0.8, CR 0.5, no polish.

    python scipy_de.py [--task paper:cubic-i] [--maxiter 50] [--seed 1]
"""

import argparse
import json
import time

import numpy as np
from scipy.optimize import differential_evolution

import robopt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="paper:cubic-i")
    parser.add_argument("--maxiter", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    problem = robopt.Problem.from_task(args.task)

    evaluations = 0

    def cost(x: np.ndarray) -> np.ndarray:
        # x is (D, S): one column per candidate; robopt takes rows.
        nonlocal evaluations
        evaluations += x.shape[1]
        return problem.cost(x.T, seed=1)

    started = time.perf_counter()
    found = differential_evolution(
        cost,
        bounds=problem.bounds,
        strategy="rand1bin",
        popsize=10,  # SciPy's population is popsize x D: 40 for the planar arm
        maxiter=args.maxiter,
        mutation=0.8,
        recombination=0.5,
        polish=False,
        tol=0,
        seed=args.seed,
        vectorized=True,
        updating="deferred",
    )
    wall_s = time.perf_counter() - started
    # SciPy's best, costed again by robopt: the same number.
    again = problem.cost(found.x, seed=1)
    print(
        json.dumps(
            {
                "task": args.task,
                "best_cost_m": float(found.fun),
                "recosted_m": again,
                "best_design": dict(zip(problem.variable_names, map(float, found.x))),
                "evaluations": evaluations,
                "wall_s": wall_s,
            }
        )
    )


if __name__ == "__main__":
    main()
