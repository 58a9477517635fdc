"""What a Python session sees around the work: the GIL released, Ctrl-C,
and the examples, each run as a user would run it."""

import json
import signal
import subprocess
import sys
import threading
import time

import numpy as np

import robopt
from conftest import ROOT, shm_entries

EXAMPLES = ROOT / "python" / "examples"


def test_the_gil_is_released_while_costing():
    problem = robopt.Problem.from_toml(ROOT / "examples" / "ur5-like-6r.toml")
    b = problem.bounds
    designs = np.random.default_rng(1).uniform(b[:, 0], b[:, 1], size=(150, len(b)))
    counted, stop = [0], threading.Event()

    def count():
        while not stop.is_set():
            counted[0] += 1

    counter = threading.Thread(target=count)
    counter.start()
    try:
        time.sleep(0.05)
        before = counted[0]
        started = time.perf_counter()
        problem.cost(designs, workers=1)
        took = time.perf_counter() - started
        during = counted[0] - before
    finally:
        stop.set()
        counter.join()
    # A pure-Python loop counts millions a second; with the GIL held it
    # could not have counted at all until the cost returned.
    assert took > 0.1, f"the cost took only {took:.3f} s: too short to tell"
    assert during > 20_000 * took, f"{during} counts in {took:.2f} s"


SESSION = """
import signal, sys, time
import numpy as np
import robopt
# Ctrl-C raises KeyboardInterrupt even where the test runner was started
# with SIGINT ignored (a background job), which the child would inherit.
signal.signal(signal.SIGINT, signal.default_int_handler)
problem = robopt.Problem.from_task("paper:cubic-i")
expected = problem.cost([0.4, 0.4, 3.0, 3.0])
b = problem.bounds
many = np.random.default_rng(1).uniform(b[:, 0], b[:, 1], size=(2_000_000, 4))  # before "ready"
work = {
    "run": lambda: robopt.run(problem, nof=10**8, workers=2),
    "cost": lambda: problem.cost(many, workers=2),
    "verify": lambda: problem.verify([0.4, 0.4, 3.0, 3.0], mc=50_000_000),
}[sys.argv[1]]
print("ready", flush=True)
started = time.perf_counter()
try:
    work()
    print("finished", flush=True)
except KeyboardInterrupt:
    print(f"interrupted after {time.perf_counter() - started:.2f} s", flush=True)
# The session goes on working after a Ctrl-C, with the same numbers.
assert problem.cost([0.4, 0.4, 3.0, 3.0]) == expected
print("again", flush=True)
"""


def test_ctrl_c_stops_the_work_and_the_session_goes_on(tmp_path):
    script = tmp_path / "session.py"
    script.write_text(SESSION)
    before = shm_entries()
    for work in ("run", "cost", "verify"):
        session = subprocess.Popen(
            [sys.executable, str(script), work], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        try:
            assert session.stdout.readline().strip() == "ready", session.stderr.read()
            time.sleep(0.5)
            sent = time.perf_counter()
            session.send_signal(signal.SIGINT)
            out, err = session.communicate(timeout=30)
            stopped_in = time.perf_counter() - sent
        finally:
            if session.poll() is None:
                session.kill()
                session.wait()
        assert session.returncode == 0, f"{work}: exit {session.returncode}: {err}"
        lines = out.splitlines()
        assert lines[0].startswith("interrupted after"), f"{work}: {out} {err}"
        assert lines[1] == "again", f"{work}: {out}"
        assert stopped_in < 5, f"{work}: {stopped_in:.1f} s to stop"
    assert shm_entries() == before


def example(name, *args, timeout=300):
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert done.returncode == 0, f"{name}: {done.stderr}"
    return done.stdout


def test_the_scipy_example_runs_and_its_optimum_costs_what_scipy_saw():
    out = json.loads(example("scipy_de.py", "--maxiter", 15))
    assert out["recosted_m"] == out["best_cost_m"]
    assert out["evaluations"] == 40 * 16
    problem = robopt.Problem.from_task("paper:cubic-i")
    design = [out["best_design"][n] for n in problem.variable_names]
    assert problem.cost(design) == out["best_cost_m"]
    assert out["best_cost_m"] < 1.5e-3


def test_the_optuna_example_runs():
    out = json.loads(example("optuna_search.py", "--trials", 40, "--mc", 200))
    assert out["trials"] == 40
    problem = robopt.Problem.from_task("paper:cubic-i")
    assert problem.cost(out["best_design"]) == out["best_cost_m"]
    assert 0 < out["monte_carlo_mean_m"] < 5e-3


def test_the_plot_example_draws_a_png(tmp_path):
    target = tmp_path / "history.png"
    out = example("plot_history.py", "--generations", 5, "--out", target)
    assert f"wrote {target}" in out
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert target.stat().st_size > 10_000
