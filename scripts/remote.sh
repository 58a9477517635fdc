#!/usr/bin/env bash
# A remote worker against a local one. Makes two network namespaces joined
# by a veth pair (two "hosts", addresses only inside them; needs root and
# `ip`), and alternates K rounds (default 5) of the study's DE case
# (cubic-i, NP 40) with
#   local:  robopt --workers 1                      (one worker, shared memory)
#   remote: robopt --workers 0 --listen … --credentials …  in one namespace,
#           robopt-worker --connect … --threads 1   in the other (zenoh, TCP)
# at 50 and 550 generations. Prints median wall times, the time per
# generation (the difference of the two, so start-up and shutdown cancel),
# the worker's items/s (items sent / wall of the long run), and whether the
# numbers agree.
#
#   sudo scripts/remote.sh [K]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-5}
cargo build --release --workspace --quiet
dir=$(mktemp -d)
c=rbpc$$ w=rbpw$$ net=10.199.$(( $$ % 250 ))
cleanup() { ip netns del "$c" 2>/dev/null || true; ip netns del "$w" 2>/dev/null || true; rm -rf "$dir"; }
trap cleanup EXIT
ip netns add "$c"; ip netns add "$w"
ip link add "rbvc$$" type veth peer name "rbvw$$"
ip link set "rbvc$$" netns "$c"; ip link set "rbvw$$" netns "$w"
ip -n "$c" addr add "$net.1/24" dev "rbvc$$"; ip -n "$w" addr add "$net.2/24" dev "rbvw$$"
for ns in "$c" "$w"; do ip -n "$ns" link set lo up; done
ip -n "$c" link set "rbvc$$" up; ip -n "$w" link set "rbvw$$" up
echo "robopt:$(head -c 12 /dev/urandom | od -An -tx1 | tr -d ' \n')" > "$dir/credentials"
chmod 600 "$dir/credentials"
bin=$PWD/target/release
port=7447
for round in $(seq "$rounds"); do
  for gens in 50 550; do
    "$bin/robopt" run --task paper:cubic-i --generations "$gens" --workers 1 \
      --out "$dir/local-$gens-$round" > /dev/null
    port=$((port + 1))
    ip netns exec "$c" "$bin/robopt" run --task paper:cubic-i --generations "$gens" --workers 0 \
      --listen "tcp/$net.1:$port" --credentials "$dir/credentials" --out "$dir/remote-$gens-$round" > /dev/null 2>&1 &
    ip netns exec "$w" "$bin/robopt-worker" --connect "tcp/$net.1:$port" --once --credentials "$dir/credentials" \
      --threads 1 2> /dev/null
    wait
  done
done
python3 - "$dir" "$rounds" <<'PY'
import json, statistics, sys
d, rounds = sys.argv[1], int(sys.argv[2])
def load(kind, gens, r):
    return json.load(open(f"{d}/{kind}-{gens}-{r}/result.json"))
print(f"study DE case (cubic-i, NP 40), {rounds} alternated rounds, medians:")
same = True
for kind in ("local", "remote"):
    short = [load(kind, 50, r) for r in range(1, rounds + 1)]
    long = [load(kind, 550, r) for r in range(1, rounds + 1)]
    w50 = statistics.median(x["wall_s"] for x in short)
    w550 = statistics.median(x["wall_s"] for x in long)
    per_gen = (w550 - w50) / 500 * 1e3
    items = statistics.median(x["pool"]["items_sent"] / x["wall_s"] for x in long)
    print(f"  {kind:6}: 50 generations {w50:.3f} s, 550 generations {w550:.3f} s, "
          f"{per_gen:.2f} ms per generation, {items:,.0f} items/s over the long run")
    same &= all(x["best_cost_m"] == load("local", g, 1)["best_cost_m"] for g, xs in ((50, short), (550, long)) for x in xs)
print(f"best costs identical, local and remote: {same}")
PY
