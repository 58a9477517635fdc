#!/usr/bin/env bash
# Scaling benchmark of the worker pool on a heavy case (Tg 2 s, 100
# generations of DE, NP 40): alternates runs with 0 (in-process), 1 and 2
# workers, K rounds (default 5), and prints the median wall time of each, the
# speed-up of 2 workers over 1, and the dispatch overhead per generation
# (median wall with 1 worker minus median in-process wall, over the
# generations; it includes starting and stopping the worker).
#
#   scripts/scaling.sh [K]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-5}
cargo build --release --workspace --quiet
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
printf '[task]\nduration = 2.0\n' > "$dir/heavy.toml"
for round in $(seq "$rounds"); do
  for workers in 0 1 2; do
    target/release/robopt run --problem "$dir/heavy.toml" --generations 100 --seed 1 \
      --workers "$workers" --out "$dir/r$round-w$workers" > /dev/null
  done
done
python3 - "$dir" "$rounds" <<'PY'
import json, statistics, sys
d, rounds = sys.argv[1], int(sys.argv[2])
wall = {w: [json.load(open(f"{d}/r{r}-w{w}/result.json"))["wall_s"] for r in range(1, rounds + 1)] for w in (0, 1, 2)}
costs = {json.load(open(f"{d}/r{r}-w{w}/result.json"))["best_cost_m"] for r in range(1, rounds + 1) for w in (0, 1, 2)}
med = {w: statistics.median(v) for w, v in wall.items()}
gens = 101
print(f"heavy case (Tg 2 s, NP 40, 100 generations), {rounds} alternated rounds, median wall time:")
for w in (0, 1, 2):
    print(f"  workers {w}: {med[w]:.3f} s   (runs: {', '.join(f'{x:.3f}' for x in wall[w])})")
print(f"speed-up 2 workers over 1: {med[1] / med[2]:.2f}x")
print(f"dispatch overhead per generation (1 worker vs in-process): {(med[1] - med[0]) / gens * 1e3:.2f} ms")
print(f"best costs identical across all runs: {len(costs) == 1}")
PY
