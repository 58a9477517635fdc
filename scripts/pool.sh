#!/usr/bin/env bash
# Launch a coordinator plus N workers by hand on this machine, the way a user
# scales a run: the workers join the pool by name, the coordinator waits for
# them (--no-spawn), and everything is stopped when the run ends or on Ctrl-C.
#
#   scripts/pool.sh [N] [robopt run arguments...]
#   scripts/pool.sh 2 --task paper:cubic-i --seed 7 --out runs/by-hand
set -euo pipefail
cd "$(dirname "$0")/.."
workers=${1:-2}
shift || true
cargo build --release --workspace --quiet
pool="byhand-$$"
pids=()
stop() { for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done; wait "${pids[@]}" 2>/dev/null || true; }
trap stop EXIT INT TERM
for _ in $(seq "$workers"); do
  target/release/robopt-worker --pool "$pool" --join-timeout-s 60 &
  pids+=("$!")
done
target/release/robopt run --pool "$pool" --no-spawn --workers "$workers" "$@"
