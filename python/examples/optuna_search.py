"""Optuna's TPE sampler over robopt's robust cost, one trial a design.

Optuna proposes a design, robopt costs it; an infeasible design is reported
to Optuna as a pruned trial so that it does not skew the model. Its best is
then checked by Monte Carlo (``problem.verify``).

    python optuna_search.py [--task paper:cubic-i] [--trials 200] [--seed 1]
"""

import argparse
import json
import math

import optuna

import robopt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="paper:cubic-i")
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--mc", type=int, default=2000)
    args = parser.parse_args()

    problem = robopt.Problem.from_task(args.task)
    names, bounds = problem.variable_names, problem.bounds

    def objective(trial: optuna.Trial) -> float:
        design = [trial.suggest_float(n, lo, hi) for n, (lo, hi) in zip(names, bounds)]
        cost = problem.cost(design, seed=1)
        if not math.isfinite(cost):
            raise optuna.TrialPruned()  # infeasible: out of reach of the task
        return cost

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=args.seed))
    study.optimize(objective, n_trials=args.trials)
    best = study.best_params
    check = problem.verify(best, mc=args.mc, seed=1)
    print(
        json.dumps(
            {
                "task": args.task,
                "trials": len(study.trials),
                "best_cost_m": study.best_value,
                "best_design": best,
                "monte_carlo_mean_m": check["mc"]["mean_m"],
            }
        )
    )


if __name__ == "__main__":
    main()
