#!/usr/bin/env bash
# robopt's optimizers against the reference implementations on the same
# functions, boxes and budgets: CMA-ES with IPOP restarts against pycma
# (`cma`, Hansen's own), and jDE and DE/rand/1/bin against pygmo's `sade`
# (variant_adptv = 1 is jDE) and `de` (variant 7, rand/1/bin).
#
# Functions (compare.py and coordinator/src/optimizer/benchmark.rs define
# them the same way): sphere, ellipsoid (condition 1e6), Rosenbrock and
# Rastrigin, shifted so the minimum is at x_i = 1 + 0.1 i, in [-5, 5]^n for
# n = 4 and 10, 10 000 n evaluations (the CEC budget), seeds 1..SEEDS.
# robopt: `robopt bench --optimizers --json --seeds SEEDS`. Printed: the
# median and quartiles of the best value per optimizer, side by side.
#
#   scripts/optimizers/compare.sh [SEEDS]     (default 11; 20 min here, most of it
#                                             pycma and pygmo in Python)
#
# Environment: ROBOPT (a robopt executable; default: cargo build --release
# here), ROBOPT_OPT_CACHE (the venv; default ~/.cache/robopt-optimizers).
# One-time set-up: a venv with cma==4.6.0, pygmo==2.20.0 and numpy from PyPI.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
seeds="${1:-11}"
cache="${ROBOPT_OPT_CACHE:-$HOME/.cache/robopt-optimizers}"
if [ -z "${ROBOPT:-}" ]; then
    (cd "$repo" && cargo build --release -q -p robopt-coordinator)
    ROBOPT="$repo/target/release/robopt"
fi
if [ ! -x "$cache/venv/bin/python" ]; then
    python3 -m venv "$cache/venv"
    "$cache/venv/bin/pip" install -q "cma==4.6.0" "pygmo==2.20.0" "numpy<2.3"
fi
"$ROBOPT" bench --optimizers --json --seeds "$seeds" > "$cache/robopt.json"
"$cache/venv/bin/python" "$here/compare.py" "$cache/robopt.json" "$seeds"
