#!/usr/bin/env python3
"""Turns a robopt DH problem file (docs/model.md §7, `[arm] kind = "dh"`) and one
design into the plain-text arm description that compare.cpp reads, so that
the Pinocchio side uses the very numbers robopt reads from the same file.

    arm.py PROBLEM.toml [name=value,...]          -> the arm description
    arm.py --design PROBLEM.toml [name=value,...] -> the design as robopt's
                                                     --design name=value list
    arm.py --quiet PROBLEM.toml                   -> the problem file with its
                                                     torque_sigma set to zeros

A design variable (`{ bounds = [lo, hi] }`) not named takes the middle of its
bounds. Only what the comparison needs is supported: cylinder (or thin-rod)
link bodies, joint-space tasks; anything else is refused, never guessed.
Needs Python 3.11+ (tomllib, standard library only).
"""
import re
import sys
import tomllib

KEYS = ("a", "d", "alpha", "theta", "m")


def fail(message):
    sys.exit(f"arm.py: {message}")


def quiet(path):
    """The file's text with `torque_sigma` set to zeros (no disturbance),
    checked by parsing the result."""
    with open(path, "rb") as f:
        problem = tomllib.load(f)
    n = len(problem.get("disturbance", {}).get("torque_sigma", []))
    text = open(path, encoding="utf-8").read()
    zeros = "[" + ", ".join(["0.0"] * n) + "]"
    text, count = re.subn(r"(?m)^(\s*torque_sigma\s*=\s*)\[[^\]]*\]", lambda m: m.group(1) + zeros, text)
    if n and count != 1:
        fail(f"{path}: cannot find the one torque_sigma line to zero")
    sigma = tomllib.loads(text).get("disturbance", {}).get("torque_sigma", [])
    if any(s != 0.0 for s in sigma):
        fail(f"{path}: torque_sigma is not zero after editing")
    sys.stdout.write(text)


def main(argv):
    if len(argv) == 2 and argv[0] == "--quiet":
        quiet(argv[1])
        return
    design_only = bool(argv) and argv[0] == "--design"
    if design_only:
        argv = argv[1:]
    if not 1 <= len(argv) <= 2:
        fail("usage: arm.py [--design] PROBLEM.toml [name=value,...] | arm.py --quiet PROBLEM.toml")
    with open(argv[0], "rb") as f:
        problem = tomllib.load(f)
    given = {}
    if len(argv) == 2 and argv[1]:
        for part in argv[1].split(","):
            name, _, value = part.partition("=")
            given[name.strip()] = float(value)

    arm = problem.get("arm", {})
    if arm.get("kind") != "dh":
        fail(f'{argv[0]}: [arm] kind must be "dh"')
    links = arm.get("link", [])
    n = len(links)
    if not 1 <= n <= 7:
        fail(f"{argv[0]}: {n} links (1 to 7)")

    # Each parameter: (value, tolerance); design variables key-major.
    values = [{} for _ in links]
    names = []
    for key in KEYS:
        for i, link in enumerate(links, start=1):
            if key == "m" and "m" not in link:
                fail(f"link {i} gives no m")
            spec = link.get(key, 0.0)
            if isinstance(spec, dict):
                tolerance = float(spec.get("tolerance", 0.0))
                if "bounds" in spec:
                    name = f"{key}{i}"
                    lo, hi = (float(b) for b in spec["bounds"])
                    value = given.pop(name, (lo + hi) / 2)
                    names.append((name, value))
                else:
                    value = float(spec["value"])
            else:
                value, tolerance = float(spec), 0.0
            values[i - 1][key] = (value, tolerance)
    if given:
        fail(f"not design variables of {argv[0]}: {', '.join(sorted(given))}")
    if design_only:
        print(",".join(f"{name}={value!r}" for name, value in names))
        return

    for i, link in enumerate(links, start=1):
        for key in ("com", "inertia", "inertia_mass"):
            if key in link:
                fail(f"link {i}: explicit {key} is not supported here (cylinder bodies only)")
    task = problem.get("task", {})
    if "start_q" not in task or "destination_q" not in task:
        fail("only joint-space tasks (start_q, destination_q) are supported here")
    disturbance = problem.get("disturbance", {})
    sigma = disturbance.get("torque_sigma", [0.0] * n)
    gravity = arm.get("gravity", [0.0, 0.0, -9.81])
    tool = arm.get("tool", [0.0, 0.0, 0.0])
    dt = problem.get("simulation", {}).get("dt", 0.001)
    for label, vector in (("start_q", task["start_q"]), ("destination_q", task["destination_q"]), ("torque_sigma", sigma)):
        if len(vector) != n:
            fail(f"{label} has {len(vector)} values, the arm {n} joints")

    def row(label, numbers):
        print(label, " ".join(repr(float(x)) for x in numbers))

    print("joints", n)
    row("gravity", gravity)
    row("tool", tool)
    row("dt", [dt])
    print("trajectory", task.get("trajectory", "cubic"))
    row("duration", [task["duration"]])
    row("start_q", task["start_q"])
    row("destination_q", task["destination_q"])
    row("phi", [disturbance.get("phi", 0.8)])
    row("torque_sigma", sigma)
    # link  a d alpha theta m  tol_a tol_d tol_alpha tol_theta tol_m  radius friction
    for i, link in enumerate(links):
        row("link", [values[i][k][0] for k in KEYS] + [values[i][k][1] for k in KEYS]
            + [link.get("radius", 0.0), link.get("friction", 0.0)])


if __name__ == "__main__":
    main(sys.argv[1:])
