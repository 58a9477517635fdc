#!/usr/bin/env bash
# robopt from Python, timed: SciPy's DE over robopt's cost against SciPy's DE
# over the numpy peer, and the per-call overhead of problem.cost
# (scripts/python_speed.py says what is measured and how).
#
#   scripts/python_speed.sh [ROUNDS]   (default 5)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked --quiet
python=$(scripts/python-env)
"$python" scripts/python_speed.py "${1:-5}"
