#!/usr/bin/env bash
# Side by side on this machine, in one invocation: the study's DE case
# (paper:cubic-i, NP 40, 50 generations) by robopt with 2 workers, and by the
# SciPy peer (scripts/peer_scipy.py) over a numpy-vectorised robust cost.
# Installs numpy and scipy into its own virtual environment (target/peer-venv).
# Runs are alternated (peer, robopt, peer, ...). Each side is timed two ways:
#   - the optimisation itself: the peer's differential_evolution call, and
#     robopt's wall_s (result.json: from starting the worker pool to the end
#     of the run, workers stopped and the pool removed);
#   - the whole process, start to exit (interpreter start and imports for the
#     peer, executable start and output files for robopt).
# Prints the medians, both best costs and both ratios.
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
python3 - "$dir" "$rounds" "$venv/bin/python" <<'PY'
import json, statistics, subprocess, sys, time
d, rounds, python = sys.argv[1], int(sys.argv[2]), sys.argv[3]
peer, ours = [], []
for r in range(rounds):
    started = time.perf_counter()
    out = subprocess.run([python, "scripts/peer_scipy.py", "1"], check=True, capture_output=True, text=True).stdout
    peer.append((time.perf_counter() - started, json.loads(out)))
    started = time.perf_counter()
    subprocess.run(["target/release/robopt", "run", "--task", "paper:cubic-i", "--seed", "1", "--workers", "2",
                    "--out", f"{d}/robopt-{r}"], check=True, stdout=subprocess.DEVNULL)
    ours.append((time.perf_counter() - started, json.load(open(f"{d}/robopt-{r}/result.json"))))
median = statistics.median
peer_run, our_run = median(p[1]["wall_s"] for p in peer), median(o[1]["wall_s"] for o in ours)
peer_proc, our_proc = median(p[0] for p in peer), median(o[0] for o in ours)
print(f"DE on paper:cubic-i, NP 40, 50 generations, {rounds} alternated rounds, medians")
print(f"  SciPy peer (numpy {peer[0][1]['numpy']}, scipy {peer[0][1]['scipy']}, vectorised population): "
      f"optimisation {peer_run:.3f} s, process {peer_proc:.3f} s, best cost {peer[0][1]['best_cost_m']:.6e} m, "
      f"{peer[0][1]['nof']} evaluations")
print(f"  robopt, 2 workers: optimisation {our_run:.4f} s, process {our_proc:.4f} s, "
      f"best cost {ours[0][1]['best_cost_m']:.6e} m, {ours[0][1]['nof']} evaluations")
print(f"  robopt is {peer_run / our_run:.1f}x faster (optimisation against optimisation), "
      f"{peer_proc / our_proc:.1f}x (process against process)")
print("  optimisation runs (s): peer " + ", ".join(f"{p[1]['wall_s']:.3f}" for p in peer)
      + "; robopt " + ", ".join(f"{o[1]['wall_s']:.4f}" for o in ours))
print("  process runs (s): peer " + ", ".join(f"{p[0]:.3f}" for p in peer)
      + "; robopt " + ", ".join(f"{o[0]:.4f}" for o in ours))
PY
