"""The Python API against the command line (bit for bit), against itself
(worker counts, round trips) and against bad input."""

import json
import math

import numpy as np
import pytest

import robopt
from conftest import ROOT, child_pids, shm_entries

ELBOW = ROOT / "examples" / "elbow-3r.toml"
UR5 = ROOT / "examples" / "ur5-like-6r.toml"


def csv(design) -> str:
    return ",".join(repr(float(v)) for v in design)


def inside(problem, count, seed=7):
    """`count` designs drawn uniformly in the problem's bounds."""
    b = problem.bounds
    return np.random.default_rng(seed).uniform(b[:, 0], b[:, 1], size=(count, len(b)))


# --- the numbers are the command line's --------------------------------------

CASES = [
    ("--task", "paper:cubic-i", [0.4, 0.4, 3.0, 3.0], {}),
    ("--task", "paper:quintic-iv", [0.45, 0.35, 2.0, 4.0], {}),
    ("--task", "paper:det-cubic", [0.3, 0.5, 1.5, 2.5], {}),
    ("--task", "paper:cubic-ii", [0.5, 0.45, 2.0, 1.2], {"estimator": "sobol", "samples": 16, "replicates": 2}),
    ("--problem", ELBOW, [0.4, 0.35, 2.5, 1.5], {}),
    ("--problem", ELBOW, [0.42, 0.3, 3.0, 1.0], {"estimator": "lhs", "samples": 12, "objective": "mean+ks", "k": 2.0}),
]


def problem_of(flag, name, robust):
    problem = robopt.Problem.from_task(name) if flag == "--task" else robopt.Problem.from_toml(name)
    return problem.with_robust(**robust) if robust else problem


def robust_flags(robust):
    return [x for key, value in robust.items() for x in (f"--{key}", str(value))]


@pytest.mark.parametrize("flag,name,design,robust", CASES)
def test_cost_is_the_command_lines_to_the_bit(cli, flag, name, design, robust):
    problem = problem_of(flag, name, robust)
    for seed in (1, 5):
        reference = cli("cost", flag, name, "--design", csv(design), "--seed", seed, "--json", *robust_flags(robust))
        cost, details = problem.cost(design, seed=seed, return_details=True)
        assert cost == reference["cost"]
        assert details["feasible"] == reference["feasible"]
        assert details["errors"].tolist() == reference["corner_errors_m"]
        assert len(details["errors"]) == problem.simulations == reference["robust"]["simulations_per_candidate"]
        # The same design in a batch of others costs the same.
        batch = np.vstack([inside(problem, 3), design, inside(problem, 2, seed=8)])
        assert problem.cost(batch, seed=seed)[3] == reference["cost"]


@pytest.mark.parametrize(
    "flag,name,optimizer,budget",
    [
        ("--task", "paper:cubic-i", "de", ["--generations", "6"]),
        ("--task", "paper:quintic-v", "lshade", ["--nof", "500"]),
        ("--problem", ELBOW, "cmaes", ["--nof", "150"]),
    ],
)
def test_a_run_is_the_command_lines_to_the_bit(cli, tmp_path, flag, name, optimizer, budget):
    # The command line with a pool of 2 worker processes, Python on 3 threads.
    cli("run", flag, name, "--optimizer", optimizer, "--seed", 3, *budget, "--workers", 2, "--out", tmp_path / "run",
        parse=False)
    reference = json.loads((tmp_path / "run" / "result.json").read_text())
    keys = dict(zip(budget[::2], budget[1::2]))
    result = robopt.run(
        problem_of(flag, name, {}),
        optimizer=optimizer,
        seed=3,
        workers=3,
        generations=int(keys["--generations"]) if "--generations" in keys else None,
        nof=int(keys["--nof"]) if "--nof" in keys else None,
    )
    mine = result.to_dict()
    for key in ("best_cost_m", "best_design", "nof", "generations", "corner_simulations", "history",
                "infeasible_candidates", "diverged_candidates", "optimizer", "population", "budget_nof", "seed",
                "optimizer_settings", "robust", "problem", "task", "source"):
        assert mine[key] == reference[key], key
    assert result.best_cost == reference["best_cost_m"]
    assert result.best_design == reference["best_design"]
    assert result.nof == reference["nof"]
    assert result.history["best_cost"].tolist() == [r["best_cost_m"] for r in reference["history"]]
    assert not result.stopped


def test_simulate_is_the_command_lines_to_the_bit(cli, tmp_path):
    problem = robopt.Problem.from_task("paper:cubic-i")
    design, actual = [0.4, 0.4, 3.0, 3.0], [0.4001, 0.3999, 3.003, 2.997]
    reference = cli("simulate", "--task", "paper:cubic-i", "--design", csv(design), "--actual", csv(actual),
                    "--seed", 4, "--json", "--trajectory-csv", tmp_path / "t.csv")
    mine = problem.simulate(design, actual=actual, seed=4, trajectory=True)
    assert mine["final_error_m"] == reference["final_error_m"]
    assert mine["final_q"].tolist() == reference["final_q"]
    assert mine["final_qd"].tolist() == reference["final_qd"]
    table = np.genfromtxt(tmp_path / "t.csv", delimiter=",", names=True)
    for column in table.dtype.names:
        assert np.array_equal(mine["trajectory"][column], table[column], equal_nan=True), column
    t = mine["trajectory"]
    assert len(t["t_s"]) == problem.steps + 1
    assert [t["theta1_rad"][-1], t["theta2_rad"][-1]] == reference["final_q"]
    assert math.isnan(t["tau1_nm"][-1]) and not math.isnan(t["tau1_nm"][-2])

    # A torque disturbance given as an array is the file given to --torque-noise-file.
    noise = np.random.default_rng(3).normal(0, 0.02, size=(problem.steps, 2))
    np.savetxt(tmp_path / "noise.csv", noise, delimiter=",", fmt="%.17g")
    reference = cli("simulate", "--task", "paper:cubic-i", "--design", csv(design), "--json",
                    "--torque-noise-file", tmp_path / "noise.csv")
    mine = problem.simulate(design, torque_noise=noise)
    assert mine["final_error_m"] == reference["final_error_m"]
    assert mine["final_error_m"] != problem.simulate(design)["final_error_m"]


def test_a_dh_simulation_takes_other_parameters_by_name(cli):
    problem = robopt.Problem.from_toml(ELBOW)
    design = [0.4, 0.35, 2.5, 1.5]
    reference = cli("simulate", "--problem", ELBOW, "--design", csv(design), "--actual", "a2=0.401,m3=1.52",
                    "--json")
    mine = problem.simulate(design, actual={"a2": 0.401, "m3": 1.52})
    assert mine["final_error_m"] == reference["final_error_m"]
    assert mine["final_error_m"] != problem.simulate(design)["final_error_m"]


def test_a_dh_actual_by_name_refuses_what_is_not_a_name():
    problem = robopt.Problem.from_toml(ELBOW)
    for actual, match in [({"a2,m3": 0.4}, r"key 'a2,m3'"), ({"a2": "x"}, r"actual\['a2'\] = 'x'"),
                          ({"a2": math.nan}, r"a2 = nan: must be finite"), ({"zz": 0.4}, r"zz")]:
        with pytest.raises(ValueError, match=match):
            problem.simulate([0.4, 0.35, 2.5, 1.5], actual=actual)


def test_verify_is_the_command_lines_to_the_bit(cli):
    problem = robopt.Problem.from_task("paper:quintic-ii")
    design = [0.45, 0.4, 2.0, 2.0]
    reference = cli("verify", "--task", "paper:quintic-ii", "--design", csv(design), "--mc", 400, "--seed", 2,
                    "--json")
    mine = problem.verify(design, mc=400, seed=2)
    assert mine["truth"] == reference["truth"]
    assert mine["mc"] == reference["mc"]
    assert mine["estimators"] == reference["estimators"]
    assert mine["truth"]["low"] < mine["truth"]["value"] < mine["truth"]["high"]


# --- the same numbers whatever the threads -------------------------------------


def test_worker_count_changes_no_number():
    problem = robopt.Problem.from_toml(ELBOW).with_robust(estimator="sobol", samples=8)
    designs = inside(problem, 37)
    one, details = problem.cost(designs, seed=2, workers=1, return_details=True)
    for workers in (2, 3, 8):
        again, more = problem.cost(designs, seed=2, workers=workers, return_details=True)
        assert again.tobytes() == one.tobytes(), workers
        assert more["errors"].tobytes() == details["errors"].tobytes()
    planar = robopt.Problem.from_task("paper:cubic-iii")
    runs = [robopt.run(planar, seed=9, generations=8, workers=w).to_dict() for w in (1, 2, 5)]
    for other in runs[1:]:
        assert other["history"] == runs[0]["history"]
        assert other["best_design"] == runs[0]["best_design"]


def test_a_seed_gives_its_own_numbers_and_the_same_again():
    problem = robopt.Problem.from_task("paper:cubic-i")
    designs = inside(problem, 10)
    a, b, c = (problem.cost(designs, seed=s) for s in (1, 1, 2))
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)


# --- shapes, dtypes, infeasible and bad input ----------------------------------


def test_shapes_and_dtypes():
    problem = robopt.Problem.from_task("paper:cubic-i")
    assert problem.variable_names == ["l1", "l2", "m1", "m2"]
    assert problem.units == ["m", "m", "kg", "kg"]
    assert problem.bounds.shape == (4, 2) and problem.bounds.dtype == np.float64
    designs = inside(problem, 6)
    costs = problem.cost(designs)
    assert costs.shape == (6,) and costs.dtype == np.float64
    assert isinstance(problem.cost(designs[0]), float)
    assert problem.cost(designs[0]) == costs[0]
    assert problem.cost(dict(zip(["m2", "m1", "l2", "l1"], designs[0][::-1]))) == costs[0]
    assert problem.cost(designs.tolist()).tolist() == costs.tolist()
    assert problem.cost(np.asfortranarray(designs)).tolist() == costs.tolist()
    assert problem.cost(designs.astype(np.float32)).shape == (6,)
    costs, details = problem.cost(designs, return_details=True)
    assert details["feasible"].dtype == bool and details["feasible"].shape == (6,)
    assert details["diverged"].dtype == bool and details["violation"].shape == (6,)
    assert details["errors"].shape == (6, 8) and details["errors"].dtype == np.float64
    assert np.allclose(details["errors"].mean(axis=1), costs, rtol=1e-12, atol=0)
    costs[0] = 1.0  # the arrays are the caller's
    assert problem.cost(np.empty((0, 4))).shape == (0,)
    dh = robopt.Problem.from_toml(UR5)
    assert dh.kind == "dh" and dh.bounds.shape == (5, 2) and dh.simulations == 64
    costs, details = dh.cost(inside(dh, 3), return_details=True)
    assert details["errors"].shape == (3, 64)


def test_infeasible_designs_cost_inf_with_their_violation(cli):
    problem = robopt.Problem.from_task("paper:cubic-i")
    outside = [0.61, 0.4, 3.0, 3.0]  # l1 above its bound
    short = [0.2, 0.2, 3.0, 3.0]  # the task's points out of reach
    negative = [-0.4, 0.4, 3.0, 3.0]
    huge = [1e300, 0.4, 3.0, 3.0]
    tiny = [5e-324, 0.4, 3.0, 3.0]  # subnormal
    good = [0.4, 0.4, 3.0, 3.0]
    costs, details = problem.cost([outside, short, negative, huge, tiny, good], return_details=True)
    assert np.isinf(costs[:5]).all() and np.isfinite(costs[5])
    assert details["feasible"].tolist() == [False] * 5 + [True]
    assert (details["violation"][:5] > 0).all() and details["violation"][5] == 0
    assert np.isnan(details["errors"][:5]).all()
    reference = cli("cost", "--task", "paper:cubic-i", "--design", csv(outside), "--json")
    assert details["violation"][0] == reference["violation"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_designs_are_refused_by_name(bad):
    problem = robopt.Problem.from_task("paper:cubic-i")
    designs = inside(problem, 3)
    designs[2, 1] = bad
    with pytest.raises(ValueError, match=rf"designs\[2, 1\] \(l2\) = {bad}: must be finite"):
        problem.cost(designs)
    with pytest.raises(ValueError, match=rf"design: l2 = {bad}: must be finite"):
        problem.simulate(designs[2])


@pytest.mark.parametrize(
    "designs,match",
    [
        (np.zeros((3, 5)), r"shape \(3, 5\); want \(P, 4\) or \(4,\)"),
        (np.zeros(3), r"shape \(3,\)"),
        (np.zeros((2, 2, 4)), r"shape \(2, 2, 4\)"),
        ([[0.4, 0.4], [1, 2, 3, 4]], r"not an array of numbers"),
        ("abc", r"not an array of numbers"),
    ],
)
def test_designs_of_the_wrong_shape_are_refused(designs, match):
    with pytest.raises(ValueError, match=match):
        robopt.Problem.from_task("paper:cubic-i").cost(designs)


def test_bad_arguments_name_the_field_and_value():
    problem = robopt.Problem.from_task("paper:cubic-i")
    cases = [
        (lambda: problem.cost([0.4] * 4, seed=-1), r"seed = -1"),
        (lambda: problem.cost([0.4] * 4, seed=1.5), r"seed = 1.5"),
        (lambda: problem.cost([0.4] * 4, workers=0), r"workers = 0"),
        (lambda: problem.verify([0.4] * 4, mc=0), r"mc = 0"),
        (lambda: problem.simulate({"l1": 0.4}), r"missing l2, m1, m2"),
        (lambda: problem.simulate([0.4, 0.4, 3, 3], torque_noise=np.zeros((10, 2))), r"torque_noise: shape \(10, 2\)"),
        (lambda: problem.with_robust(estimator="bogus"), r"estimator.*bogus"),
        (lambda: problem.with_robust(estimator="sobol", samples=12), r"samples.*12"),
        (lambda: robopt.run(problem, optimizer="nope"), r'optimizer = "nope": the optimizers are de, ga'),
        (lambda: robopt.run(problem, generations=0), r"generations = 0"),
        (lambda: robopt.run(problem, generations=5, nof=100), r"generations and nof"),
        (lambda: robopt.run(problem, population=3, generations=2), r"population 3"),
        (lambda: robopt.run(problem, settings={"F": "x"}, generations=2), r"F"),
        (lambda: robopt.run("paper:cubic-i"), r"must be a robopt.Problem"),
        (lambda: robopt.run(problem, optimizer=3), r"optimizer = 3: must be a name"),
        (lambda: robopt.run(problem, generations=2**70), r"generations = 1180591620717411303424"),
        (lambda: robopt.run(problem, population=-1), r"population = -1"),
        (lambda: problem.verify([0.4] * 4, mc=10**12), r"mc = 1000000000000: must be a whole number in \[1, 100000000\]"),
        (lambda: problem.with_robust(estimator=1), r"estimator = 1: must be a name"),
        (lambda: problem.with_robust(objective="mean+ks", k="x"), r"k = 'x': must be a number"),
        (lambda: problem.with_robust(samples=2**70), r"samples = "),
    ]
    for call, match in cases:
        with pytest.raises(ValueError, match=match):
            call()


def test_bad_problems_are_value_errors_naming_key_and_value(tmp_path):
    with pytest.raises(ValueError, match=r"paper:nope"):
        robopt.Problem.from_task("paper:nope")
    with pytest.raises(ValueError, match=r"missing\.toml"):
        robopt.Problem.from_toml(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[task\n")
    with pytest.raises(ValueError, match=r"broken\.toml"):
        robopt.Problem.from_toml(broken)
    base = robopt.Problem.from_task("paper:cubic-i").to_dict()
    bad = json.loads(json.dumps(base))
    bad["tolerance"]["l1"] = -1.0
    with pytest.raises(ValueError, match=r"tolerance\.l1.*-1"):
        robopt.Problem.from_dict(bad)
    bad = json.loads(json.dumps(base))
    bad["simulation"]["dt"] = "fast"
    with pytest.raises(ValueError, match=r"dt|fast"):
        robopt.Problem.from_dict(bad)
    with pytest.raises(ValueError, match=r"problem: .*not JSON compliant|Out of range"):
        robopt.Problem.from_dict({"simulation": {"dt": math.nan}})
    with pytest.raises(ValueError, match=r"is not a number, string"):
        robopt.Problem.from_dict({"simulation": {"dt": object()}})
    with pytest.raises(ValueError, match=r"optimizer\.name"):
        robopt.Problem.from_dict({**base, "optimizer": {"name": "simplex"}})
    with pytest.raises(ValueError, match=r"must be a dict"):
        robopt.Problem.from_dict([1, 2])


def test_a_failed_run_is_a_run_error():
    # Heavy joint friction at dt = 20 ms: explicit Euler diverges for every
    # design of the box (b·dt/I far above 2), which only the run finds out.
    problem = robopt.Problem.from_task("paper:cubic-i").to_dict()
    problem["simulation"]["dt"] = 0.02
    problem["simulation"]["friction"] = [200.0, 350.0]
    costs, details = robopt.Problem.from_dict(problem).cost([[0.4, 0.4, 3, 3]], return_details=True)
    assert np.isinf(costs[0]) and details["feasible"][0] and details["diverged"][0]
    with pytest.raises(robopt.RunError, match=r"diverged"):
        robopt.run(robopt.Problem.from_dict(problem), generations=2, population=8)


# --- problems as dicts ----------------------------------------------------------


def test_a_problem_survives_to_dict_and_from_dict():
    for problem in (robopt.Problem.from_task("paper:quintic-vi"), robopt.Problem.from_toml(UR5)):
        data = problem.to_dict()
        again = robopt.Problem.from_dict(data)
        assert again.to_dict() == data
        designs = inside(problem, 4)
        assert again.cost(designs).tobytes() == problem.cost(designs).tobytes()


def test_a_dict_takes_numpy_numbers_and_an_optimizer_section():
    data = robopt.Problem.from_task("paper:cubic-i").to_dict()
    data["task"]["duration"] = np.float64(0.5)
    data["optimizer"] = {"name": "jde", "population": np.int64(12), "generations": 4}
    problem = robopt.Problem.from_dict(data)
    assert problem.to_dict()["optimizer"] == {"name": "jde", "population": 12, "generations": 4}
    assert problem.steps == 500
    result = robopt.run(problem, seed=2)
    assert result.optimizer == "jde" and result.nof == 12 * 5


# --- the run: callback, history ------------------------------------------------


def test_a_callback_sees_every_generation_and_may_stop_the_run():
    problem = robopt.Problem.from_task("paper:cubic-i")
    seen = []

    def watch(record):
        seen.append(record)
        return record["generation"] == 3

    result = robopt.run(problem, seed=4, generations=20, callback=watch)
    assert result.stopped
    assert [r["generation"] for r in seen] == [0, 1, 2, 3]
    assert result.nof == 40 * 4 == seen[-1]["nof"]
    assert result.history["generation"].tolist() == [0, 1, 2, 3]
    assert result.best_cost == seen[-1]["best_cost"] == result.history["best_cost"][-1]
    assert result.best_design == seen[-1]["best_design"]
    # Its first generations are those of the whole run.
    whole = robopt.run(problem, seed=4, generations=20)
    assert whole.to_dict()["history"][:4] == result.to_dict()["history"]
    assert not whole.stopped and whole.nof == 40 * 21
    assert np.all(np.diff(whole.history["best_cost"]) <= 0)

    # A callback that says stop at the last generation did not stop anything.
    last = robopt.run(problem, seed=4, generations=2, callback=lambda r: r["generation"] == 2)
    assert not last.stopped and last.nof == 40 * 3

    def fail(record):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        robopt.run(problem, seed=4, generations=20, callback=fail)


def test_nothing_is_left_behind():
    before_shm, before_children = shm_entries(), child_pids()
    problem = robopt.Problem.from_task("paper:cubic-i")
    robopt.run(problem, seed=1, generations=3, workers=4)
    problem.cost(inside(problem, 50), workers=4)
    problem.verify([0.4, 0.4, 3, 3], mc=200)
    assert shm_entries() == before_shm
    assert child_pids() == before_children


def test_the_package_lists_its_tasks_and_optimizers():
    assert "paper:cubic-i" in robopt.tasks() and len(robopt.tasks()) == 13
    assert robopt.optimizers() == ["de", "ga", "jde", "shade", "lshade", "cmaes"]
    for name in robopt.tasks():
        assert robopt.Problem.from_task(name).source == name
    assert robopt.__version__
