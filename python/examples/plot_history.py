"""A run's history with matplotlib: best and population mean cost per
generation, for two optimizers on the same task and budget.

    python plot_history.py [--task paper:cubic-i] [--generations 50] [--out history.png]
"""

import argparse

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

import robopt  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="paper:cubic-i")
    parser.add_argument("--generations", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default="history.png")
    args = parser.parse_args()

    problem = robopt.Problem.from_task(args.task)
    unit = problem.robust["cost_unit"]
    # The default objective is the mean final error in m: shown in mm.
    scale, label = (1e3, "robust cost: mean final error (mm)") if unit == "m" else (1.0, f"robust cost ({unit})")
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for optimizer, colour in (("de", "tab:blue"), ("lshade", "tab:orange")):
        result = robopt.run(problem, optimizer=optimizer, seed=args.seed, nof=40 * (args.generations + 1))
        h = result.history
        ax.plot(h["nof"], h["best_cost"] * scale, color=colour, label=f"{optimizer}: best")
        ax.plot(h["nof"], h["mean_cost"] * scale, color=colour, linestyle=":", label=f"{optimizer}: population mean")
        print(f"{optimizer}: best {result.best_cost:.6e} {unit} after {result.nof} evaluations")
    ax.set_xlabel("function evaluations (NOF)")
    ax.set_ylabel(label)
    ax.set_title(f"{problem.source}, seed {args.seed}")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
