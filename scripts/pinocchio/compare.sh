#!/usr/bin/env bash
# robopt against Pinocchio on the same arms and the same work, on one core.
#
# What is measured: the robust cost of one candidate design, i.e. every
# corner run of its orthogonal array (explicit Euler, dt of the problem,
# commanded torque + AR(1) torque disturbance, viscous friction), in
# corner-steps per second (Euler steps simulated per second), on
#   - examples/ur5-like-6r.toml   (6 joints, L64: 64 runs of 300 steps)
#   - examples/planar-2r-dh.toml  (2 joints, L8: 8 runs of 600 steps)
# robopt: `robopt bench --kernel-only --json --rounds 1`, its chain-kernel
# figure of each problem (16 random feasible designs, seed 2024) and its
# planar-2R special kernel (kind = "planar-2r", paper:cubic-i, 1000 steps).
# Every robopt figure includes building the candidate's plan (end
# configurations and commanded torque) and its corner arms.
# Pinocchio: compare.cpp, built header-only against the headers of the `pin`
# wheel (Eigen from cmeel-eigen, Boost from cmeel-boost) with
# -O3 -march=native (the wheel's prebuilt library is SSE2-only and is not
# linked), on one fixed design (the middle of each design variable's
# bounds): per candidate the corner models updated in place, the plan
# (rnea along the trajectory: the commanded torque) and the runs with `aba`
# each step (and, as a second figure, CRBA + Cholesky, the algorithm
# robopt's kernel uses). Its figure counts all three, like robopt's; the
# simulation alone is shown beside it.
#
# First the arms are checked to be the same: the nominal run without
# disturbance (final tool point) and every corner's error without
# disturbance, by Pinocchio and by `robopt simulate` / `robopt cost` on the
# same design, must agree within 1e-9 m, or the script stops.
# Then ROUNDS alternated rounds (Pinocchio, robopt, Pinocchio, ...), pinned
# to one core (taskset -c ${PIN_CPU:-0} where taskset exists); medians.
#
#   scripts/pinocchio/compare.sh [ROUNDS]        (default 5; ~12 s a round)
#
# Environment: ROBOPT (a robopt executable; default: cargo build --release
# in this repository), ROBOPT_PIN_CACHE (the venv and the compiled program;
# default ~/.cache/robopt-pinocchio), PIN_SECONDS (length of one Pinocchio
# measurement, default 2), PIN_CPU (the core, default 0).
# One-time set-up: a Python venv with pin==4.1.0, cmeel-eigen==3.4.1 and
# cmeel-boost==1.90.0 from PyPI (~500 MB), and a 1-3 minute compile.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
rounds=${1:-5}
seconds=${PIN_SECONDS:-2}
cache=${ROBOPT_PIN_CACHE:-$HOME/.cache/robopt-pinocchio}
arms=(ur5-like-6r planar-2r-dh)
# Same arm, same Euler steps: the two sides differ only by rounding (about
# 1e-16 m here; docs/model.md §7: two correct implementations agree to 1e-13 m on a
# joint-space task). 1e-9 m leaves room for other compilers and processors
# yet catches any modelling difference: 1 g more on the UR5's last link moves
# its final tool point by 1.5e-7 m, a 0.5 mm larger radius of link 2 by 5e-8 m.
tolerance=1e-9

pin_version=4.1.0
eigen_version=3.4.1
boost_version=1.90.0

say() { printf '%s\n' "$*" >&2; }
die() { say "compare.sh: $*"; exit 1; }
[[ $rounds =~ ^[1-9][0-9]*$ ]] || die "ROUNDS must be a positive whole number, not '$rounds'"

# 1. Pinocchio's headers, in a venv of their own.
venv=$cache/venv-pin$pin_version
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import pinocchio' 2>/dev/null; then
  say "creating $venv (pin==$pin_version cmeel-eigen==$eigen_version cmeel-boost==$boost_version)"
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check \
    "pin==$pin_version" "cmeel-eigen==$eigen_version" "cmeel-boost==$boost_version"
fi
python=$venv/bin/python
prefix=$("$python" -c 'import sysconfig, pathlib
for key in ("platlib", "purelib"):
    p = pathlib.Path(sysconfig.get_paths()[key]) / "cmeel.prefix"
    if (p / "include/pinocchio/config.hpp").exists():
        print(p); break')
[ -n "$prefix" ] || die "no cmeel.prefix/include/pinocchio in $venv"
include=$prefix/include
[ -f "$include/eigen3/Eigen/Core" ] || die "no Eigen headers under $include/eigen3 (cmeel-eigen)"
[ -f "$include/boost/variant.hpp" ] || die "no Boost headers under $include (cmeel-boost)"
header_version=$(sed -n 's/^# *define PINOCCHIO_VERSION "\(.*\)"/\1/p' "$include/pinocchio/config.hpp")
[ "$header_version" = "$pin_version" ] || die "the headers are Pinocchio $header_version, not $pin_version"
packages=$("$venv/bin/pip" list --format=freeze --disable-pip-version-check 2>/dev/null |
  grep -E '^(pin|libpinocchio|cmeel-eigen|cmeel-boost)==' | tr '\n' ' ')

# 2. compare.cpp, header-only: without PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
# every algorithm is compiled here from the headers, nothing is linked but
# the C++ runtime. The BOOST_* definitions are those of the wheel's
# pinocchio::pinocchio_headers CMake target (its boost::variant of joints
# needs longer MPL lists than Boost's default).
cxx=${CXX:-g++}
flags=(-std=c++17 -O3 -march=native -DNDEBUG
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
  -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12)
# The key: the source, the flags, the compiler and what -march=native means here.
key=$({ cat "$here/compare.cpp"; echo "${flags[*]} $include"; "$cxx" --version;
  "$cxx" -march=native -E -v - </dev/null 2>&1 | grep -- '-march=' || true; } | sha256sum | cut -c1-16)
program=$cache/compare-$key
if [ ! -x "$program" ]; then
  say "compiling compare.cpp (header-only Pinocchio, takes a minute or more)"
  "$cxx" "${flags[@]}" -isystem "$include" -isystem "$include/eigen3" \
    "$here/compare.cpp" -o "$program.tmp"
  mv "$program.tmp" "$program"
fi
if command -v ldd >/dev/null && ldd "$program" | grep -qi pinocchio; then
  die "$program links a Pinocchio library: it should be header-only"
fi

# 3. robopt.
if [ -n "${ROBOPT:-}" ]; then
  robopt=$ROBOPT
else
  (cd "$root" && cargo build --release --quiet --workspace)
  robopt=${CARGO_TARGET_DIR:-$root/target}/release/robopt
fi
[ -x "$robopt" ] || die "no robopt executable at $robopt"

pin=()
if command -v taskset >/dev/null; then pin=(taskset -c "${PIN_CPU:-0}"); fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# 4. The same arm: one design, no disturbance, both sides.
for arm in "${arms[@]}"; do
  problem=$root/examples/$arm.toml
  design=$("$python" "$here/arm.py" --design "$problem")
  "$python" "$here/arm.py" "$problem" "$design" >"$work/$arm.arm"
  "$python" "$here/arm.py" --quiet "$problem" >"$work/$arm-quiet.toml"
  echo "$design" >"$work/$arm.design"
  "$program" check "$work/$arm.arm" >"$work/$arm.pin-check"
  "$robopt" simulate --problem "$work/$arm-quiet.toml" --design "$design" --json >"$work/$arm.robopt-simulate"
  "$robopt" cost --problem "$work/$arm-quiet.toml" --design "$design" --json >"$work/$arm.robopt-cost"
done
"$python" - "$work" "$tolerance" "${arms[@]}" <<'PY' || die "Pinocchio and robopt do not simulate the same arm (see above)"
import json, math, sys
work, tolerance, arms = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
bad = False
print(f"Same arm? One design, no disturbance, Pinocchio against robopt (tolerance {tolerance:g} m):")
for arm in arms:
    pin = {}
    for line in open(f"{work}/{arm}.pin-check"):
        key, *values = line.split()
        pin[key] = [float(v) for v in values]
    sim = json.load(open(f"{work}/{arm}.robopt-simulate"))
    cost = json.load(open(f"{work}/{arm}.robopt-cost"))
    assert sim["disturbance"] == "none", sim["disturbance"]
    ours, theirs = sim["final_position"], pin["final_position"]
    d_end = math.dist(ours, theirs)
    d_corner = max(abs(a - b) for a, b in zip(cost["corner_errors_m"], pin["corner_errors"]))
    if len(cost["corner_errors_m"]) != len(pin["corner_errors"]):
        d_corner = math.inf
    d_mean = abs(cost["mean_error_m"] - pin["mean_error"][0])
    ok = max(d_end, d_corner, d_mean) <= tolerance
    bad |= not ok
    design = open(f"{work}/{arm}.design").read().strip()
    show = lambda p: "(" + ", ".join(f"{x:.12g}" for x in p) + ")"
    print(f"  {arm}, design {design}, {int(pin['steps'][0])} steps:")
    print(f"    final tool point, nominal arm: Pinocchio {show(theirs)} m")
    print(f"                                   robopt    {show(ours)} m   |difference| {d_end:.2e} m")
    print(f"    {cost['array']}, {len(cost['corner_errors_m'])} corner errors (mean {cost['mean_error_m']:.12g} m): "
          f"largest difference {d_corner:.2e} m, of the mean {d_mean:.2e} m   {'ok' if ok else 'DIFFERENT'}")
sys.exit(1 if bad else 0)
PY

# 5. Alternated rounds.
say "timing: $rounds alternated rounds of Pinocchio (${#arms[@]} arms x aba, crba; ${seconds} s each) and robopt bench, on ${pin[*]:-any core}"
for ((r = 1; r <= rounds; r++)); do
  for arm in "${arms[@]}"; do
    for fd in aba crba; do
      ${pin[@]+"${pin[@]}"} "$program" bench "$work/$arm.arm" "$seconds" "$fd" >>"$work/pin-$arm-$fd"
    done
  done
  ${pin[@]+"${pin[@]}"} "$robopt" bench --kernel-only --json --rounds 1 >"$work/robopt-$r.json"
  say "  round $r of $rounds done"
done

"$robopt" --version >"$work/robopt-version" 2>/dev/null || echo "robopt (version unknown)" >"$work/robopt-version"
"$python" - "$work" "$rounds" "$cxx ${flags[*]}" "$packages" "${pin[*]:-no taskset}" "$robopt" <<'PY'
import glob, json, statistics, sys
work, rounds, flags, packages, pinning, robopt = sys.argv[1:7]
rounds = int(rounds)
median = statistics.median

def pin_runs(arm, fd):
    rows = []
    for line in open(f"{work}/pin-{arm}-{fd}"):
        words = line.split()
        rows.append({k: float(v) for k, v in zip(words[::2], words[1::2])})
    return rows

benches = [json.load(open(f"{work}/robopt-{r}.json")) for r in range(1, rounds + 1)]
def robopt_chain(prefix):
    rows = [next(c for c in b["chain_kernel"] if c["problem"].startswith(prefix)) for b in benches]
    return rows

M = 1e6
span = lambda xs: f"{min(xs) / M:.3g}-{max(xs) / M:.3g}"
print()
print(f"Throughput, {rounds} alternated rounds, one core ({pinning}), medians over rounds (range), M corner-steps/s:")
print(f"  Pinocchio {packages.strip()}; header-only, {flags}")
print(f"  robopt: {open(work + '/robopt-version').read().strip()} ({robopt}), kernel ISA {benches[0]['kernel']['isa']}")
ratios = {}
for arm, prefix in (("ur5-like-6r", "ur5-like-6r"), ("planar-2r-dh", "planar-2r-dh")):
    ours = robopt_chain(prefix)
    our = [c["corner_steps_per_s"] for c in ours]
    print(f"  {ours[0]['problem']}, {ours[0]['runs']} runs x {ours[0]['steps']} steps a candidate:")
    print(f"    robopt chain kernel (per round: median of {ours[0]['rounds']} passes over {ours[0]['designs']} designs): "
          f"{median(our) / M:.3f} ({span(our)}), {median(c['candidate_s'] for c in ours) * 1e3:.3f} ms a candidate")
    for fd, label in (("aba", "aba"), ("crba", "crba + Cholesky")):
        rows = pin_runs(arm, fd)
        whole = [r["corner_steps_per_s"] for r in rows]
        sim = [r["sim_corner_steps_per_s"] for r in rows]
        plan_ms = median(r["plan_s"] for r in rows) * 1e3
        cand_ms = median(r["candidate_s"] for r in rows) * 1e3
        ratio = median(our) / median(whole)
        ratios[(arm, fd)] = ratio
        print(f"    Pinocchio, {label}: {median(whole) / M:.3f} ({span(whole)}), {cand_ms:.3f} ms a candidate "
              f"(of which plan {plan_ms:.3f} ms; simulation alone {median(sim) / M:.3f})"
              f"   robopt/Pinocchio = {ratio:.1f}x")
special = [b["kernel"]["corner_steps_per_s"] for b in benches]
pin2 = median(r["corner_steps_per_s"] for r in pin_runs("planar-2r-dh", "aba"))
print(f"  planar 2R special kernel (kind = \"planar-2r\", paper:cubic-i, L8 x 1000 steps, per round: median of "
      f"{benches[0]['kernel']['rounds']} passes over {benches[0]['kernel']['designs']} designs): "
      f"{median(special) / M:.3f} ({span(special)})")
print(f"    over Pinocchio aba on planar-2r-dh (same physics, 600-step task: Pinocchio's cost a step does not "
      f"depend on the task): {median(special) / pin2:.1f}x")
print("  Both sides: plan and corner arms of each candidate included; disturbance included (robopt: ChaCha8 "
      "streams, Pinocchio: mt19937_64, both drawn once and reused).")
print("  robopt costs 16 random designs, Pinocchio one fixed design (the middle of the bounds); "
      "neither side's cost a step depends on the design.")
PY
