#!/usr/bin/env bash
# Side by side on this machine, in one invocation: the study's DE case
# (paper:cubic-i, NP 40, 50 generations) by robopt with 2 workers, and by the
# SciPy peer (scripts/peer_scipy.py) over a numpy-vectorised robust cost.
# Installs numpy and scipy into its own virtual environment (target/peer-venv).
# Prints both times (median of ROUNDS runs each, alternated), both best costs
# and the ratio.
#
#   scripts/compare_peer.sh [ROUNDS]   (default 3)
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
venv=target/peer-venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet numpy scipy
fi
cargo build --release --workspace --quiet
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
for round in $(seq "$rounds"); do
  "$venv/bin/python" scripts/peer_scipy.py 1 > "$dir/peer-$round.json"
  start=$(date +%s.%N)
  target/release/robopt run --task paper:cubic-i --seed 1 --workers 2 --out "$dir/robopt-$round" > /dev/null
  end=$(date +%s.%N)
  echo "$start $end" > "$dir/robopt-$round.time"
done
python3 - "$dir" "$rounds" <<'PY'
import json, statistics, sys
d, rounds = sys.argv[1], int(sys.argv[2])
peer = [json.loads(open(f"{d}/peer-{r}.json").read()) for r in range(1, rounds + 1)]
ours = []
for r in range(1, rounds + 1):
    start, end = map(float, open(f"{d}/robopt-{r}.time").read().split())
    ours.append((end - start, json.load(open(f"{d}/robopt-{r}/result.json"))))
pw = statistics.median(p["wall_s"] for p in peer)
ow = statistics.median(o[0] for o in ours)
print(f"DE on paper:cubic-i, NP 40, 50 generations, {rounds} alternated rounds, median wall time")
print(f"  SciPy peer (numpy {peer[0]['numpy']}, scipy {peer[0]['scipy']}, vectorised population): {pw:.3f} s, "
      f"best cost {peer[0]['best_cost_m']:.6e} m, {peer[0]['nof']} evaluations")
print(f"  robopt, 2 workers (process start to exit):  {ow:.3f} s, best cost {ours[0][1]['best_cost_m']:.6e} m, "
      f"{ours[0][1]['nof']} evaluations")
print(f"  robopt is {pw / ow:.1f}x faster")
print("  runs (s): peer " + ", ".join(f"{p['wall_s']:.3f}" for p in peer) + "; robopt " + ", ".join(f"{o[0]:.3f}" for o in ours))
PY
