"""robopt from Python: the robust cost of robot-arm designs and its optimisation.

The numbers are the command line's, bit for bit: the same library costs,
runs, simulates and checks. Arrays go in and come out as numpy arrays.

    >>> import robopt
    >>> problem = robopt.Problem.from_task("paper:cubic-i")
    >>> problem.variable_names
    ['l1', 'l2', 'm1', 'm2']
    >>> costs = problem.cost(problem.bounds.mean(axis=1))   # one design: a float
    >>> result = robopt.run(problem, seed=1, generations=20)
    >>> result.best_design, result.best_cost

Bad input raises ``ValueError`` naming the field and the value; a run that
fails after its input was accepted raises :class:`RunError`. Work runs
without the GIL, on ``workers`` threads (default: every core), and Ctrl-C
stops it.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from . import _robopt
from ._robopt import RunError

__version__: str = _robopt.__version__
__all__ = ["Problem", "Result", "RunError", "run", "optimizers", "tasks", "__version__"]

ArrayLike = Union[Sequence[float], Sequence[Sequence[float]], np.ndarray, Mapping[str, float]]
DesignLike = Union[Sequence[float], np.ndarray, Mapping[str, float]]


def optimizers() -> list:
    """The names :func:`run` takes as ``optimizer``."""
    return list(_robopt.optimizers())


def tasks() -> list:
    """The built-in tasks :meth:`Problem.from_task` takes (``paper:cubic-i`` …)."""
    return list(_robopt.tasks())


def _whole(value: Any, name: str, least: int, most: Optional[int] = None) -> int:
    """``value`` as an int in [least, most], or a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} = {value!r}: must be a whole number >= {least}")
    value = int(value)
    if value < least or (most is not None and value > most):
        bound = f">= {least}" if most is None else f"in [{least}, {most}]"
        raise ValueError(f"{name} = {value}: must be a whole number {bound}")
    return value


def _text(value: Any, name: str) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{name} = {value!r}: must be a name (a string)")
    return value


def _number(value: Any, name: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a number") from None


def _seed(seed: Any) -> int:
    return _whole(seed, "seed", 0, 2**64 - 1)


def _workers(workers: Any) -> int:
    if workers is None:
        return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))
    return _whole(workers, "workers", 1, 1024)


def _json_default(value: Any) -> Any:
    """numpy scalars and arrays in a problem dict, as JSON takes them."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{value!r} ({type(value).__name__}) is not a number, string, bool, list or dict")


class Problem:
    """A design problem: the arm, the task, the tolerances, the torque
    disturbance and the robust cost (the schema of a problem file).

    Make one with :meth:`from_task`, :meth:`from_toml` or :meth:`from_dict`.
    """

    __slots__ = ("_native",)

    def __init__(self, native: "_robopt.NativeProblem") -> None:
        if not isinstance(native, _robopt.NativeProblem):
            raise TypeError("make a Problem with Problem.from_task, Problem.from_toml or Problem.from_dict")
        self._native = native

    # --- making one -------------------------------------------------------

    @classmethod
    def from_task(cls, name: str) -> "Problem":
        """A built-in task of the study, e.g. ``"paper:cubic-i"`` (see :func:`tasks`)."""
        if not isinstance(name, str):
            raise ValueError(f"task = {name!r}: must be a name such as 'paper:cubic-i'")
        return cls(_robopt.NativeProblem.from_task(name))

    @classmethod
    def from_toml(cls, path: Union[str, "os.PathLike[str]"]) -> "Problem":
        """A problem file (TOML), as ``robopt run --problem FILE`` reads it."""
        return cls(_robopt.NativeProblem.from_toml(os.fspath(path)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Problem":
        """A problem given as the TOML schema in a dict (``[arm]`` as
        ``{"arm": {...}}``), checked as a file is; :meth:`to_dict` gives one."""
        if not isinstance(data, Mapping):
            raise ValueError(f"problem = {data!r}: must be a dict of the problem file's sections")
        try:
            text = json.dumps(data, allow_nan=False, default=_json_default)
        except (TypeError, ValueError) as e:
            raise ValueError(f"problem: {e}") from None
        return cls(_robopt.NativeProblem.from_json(text))

    def to_dict(self) -> dict:
        """The problem in its file's schema, every default filled in."""
        return json.loads(self._native.to_json())

    def with_robust(
        self,
        estimator: Optional[str] = None,
        samples: Optional[int] = None,
        replicates: Optional[int] = None,
        objective: Optional[str] = None,
        k: Optional[float] = None,
        q: Optional[float] = None,
    ) -> "Problem":
        """This problem with its ``[robust]`` section changed, as the command
        line's ``--estimator``, ``--samples``, ``--replicates``,
        ``--objective``, ``--k`` and ``--q`` change it."""
        # The range checks are the [robust] section's; these only keep the
        # values to what a TOML integer holds.
        if samples is not None:
            samples = _whole(samples, "samples", -(2**63), 2**63 - 1)
        if replicates is not None:
            replicates = _whole(replicates, "replicates", -(2**63), 2**63 - 1)
        return Problem(
            self._native.with_robust(
                estimator=None if estimator is None else _text(estimator, "estimator"),
                samples=samples,
                replicates=replicates,
                objective=None if objective is None else _text(objective, "objective"),
                k=None if k is None else _number(k, "k"),
                q=None if q is None else _number(q, "q"),
            )
        )

    # --- what it is -------------------------------------------------------

    @property
    def variable_names(self) -> list:
        """The design variables, in the order of a design vector."""
        return [v[0] for v in self._native.variables()]

    @property
    def units(self) -> list:
        """Each variable's unit (``m``, ``kg``)."""
        return [v[1] for v in self._native.variables()]

    @property
    def bounds(self) -> np.ndarray:
        """The search box: an array (D, 2) of [lower, upper] per variable."""
        return np.array([[v[2], v[3]] for v in self._native.variables()], dtype=np.float64).reshape(-1, 2)

    @property
    def kind(self) -> str:
        """``"planar-2r"`` or ``"dh"``."""
        return self._native.kind

    @property
    def label(self) -> str:
        """A short name (``cubic-i``, the file's stem, ``dict``)."""
        return self._native.label

    @property
    def source(self) -> str:
        """Where the problem came from (``paper:cubic-i``, a path, ``dict``)."""
        return self._native.source

    @property
    def steps(self) -> int:
        """Simulation steps of the task, round(Tg / dt)."""
        return self._native.steps

    @property
    def joints(self) -> int:
        return self._native.joints

    @property
    def simulations(self) -> int:
        """Simulations one cost takes (the estimator's runs × replicates)."""
        return self._native.simulations

    @property
    def robust(self) -> dict:
        """How a cost is made: estimator, samples, replicates, objective, its unit."""
        return json.loads(self._native.robust_json())

    def __repr__(self) -> str:
        return f"robopt.Problem({self.source!r}, kind={self.kind!r}, variables={self.variable_names})"

    # --- designs ----------------------------------------------------------

    def _vector(self, design: DesignLike, name: str) -> list:
        """One design (by name, or the variables' values in order), checked."""
        names = self.variable_names
        if isinstance(design, Mapping):
            unknown = [k for k in design if k not in names]
            missing = [n for n in names if n not in design]
            if unknown or missing:
                raise ValueError(
                    f"{name}: {'unknown ' + ', '.join(map(str, unknown)) if unknown else ''}"
                    f"{'; ' if unknown and missing else ''}{'missing ' + ', '.join(missing) if missing else ''}"
                    f"; the variables are {', '.join(names)}"
                )
            design = [design[n] for n in names]
        try:
            values = np.asarray(design, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{name} = {design!r}: not numbers ({e})") from None
        if values.shape != (len(names),):
            raise ValueError(
                f"{name}: shape {values.shape}; a design is {len(names)} values ({', '.join(names)})"
            )
        for value, variable in zip(values, names):
            if not math.isfinite(value):
                raise ValueError(f"{name}: {variable} = {value}: must be finite")
        return [float(v) for v in values]

    def cost(
        self,
        designs: ArrayLike,
        seed: int = 1,
        *,
        return_details: bool = False,
        workers: Optional[int] = None,
    ):
        """The robust cost of each design: the problem's objective (default
        the mean final error, m) over its simulations, as ``robopt cost``
        gives it for a feasible design (the command line also reports what
        an out-of-bounds design would cost; here it costs ``inf``, as in a
        run).

        ``designs`` is an array (P, D), or one design (D,) or a dict of
        one design's values by variable name. Returns the
        costs, an array (P,) (a float for one design). A design that is
        infeasible (outside the bounds, a task point out of reach) or whose
        simulation diverged costs ``inf``.

        With ``return_details=True`` returns ``(costs, details)``, details a
        dict of arrays: ``feasible`` (P,), ``diverged`` (P,), ``violation``
        (P,) (0 when feasible), ``errors`` (P, simulations), each run's
        error in the problem's measure, m (NaN where nothing was simulated),
        and ``nominal_error_m`` (P,), the design's own error with every
        noise factor nominal and no disturbance (docs/model.md §8; inf
        where it diverged, NaN where it was not simulated).

        The costing runs without the GIL on ``workers`` threads (default
        every core); the numbers do not depend on how many.
        """
        seed = _seed(seed)
        workers = _workers(workers)
        names = self.variable_names
        if isinstance(designs, Mapping):
            designs = self._vector(designs, "design")
        try:
            values = np.asarray(designs, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"designs: not an array of numbers ({e})") from None
        single = values.ndim == 1
        if single:
            values = values[np.newaxis, :]
        if values.ndim != 2 or values.shape[1] != len(names):
            raise ValueError(
                f"designs: shape {np.shape(designs)}; want (P, {len(names)}) or ({len(names)},), "
                f"the variables {', '.join(names)} in order"
            )
        bad = np.argwhere(~np.isfinite(values))
        if len(bad):
            i, j = (int(x) for x in bad[0])
            raise ValueError(f"designs[{i}, {j}] ({names[j]}) = {values[i, j]}: must be finite")
        values = np.ascontiguousarray(values)
        out = self._native.cost(values.tobytes(), values.shape[0], seed, workers, bool(return_details))
        costs = np.frombuffer(out[0], dtype=np.float64)
        if not return_details:
            return float(costs[0]) if single else costs
        runs = self.simulations
        details = {
            "feasible": np.frombuffer(out[1], dtype=np.uint8).astype(bool),
            "diverged": np.frombuffer(out[2], dtype=np.uint8).astype(bool),
            "violation": np.frombuffer(out[3], dtype=np.float64),
            "errors": np.frombuffer(out[4], dtype=np.float64).reshape(-1, runs),
            "nominal_error_m": np.frombuffer(out[5], dtype=np.float64),
        }
        if single:
            return float(costs[0]), {k: v[0] for k, v in details.items()}
        return costs, details

    def simulate(
        self,
        design: DesignLike,
        actual: Optional[DesignLike] = None,
        torque_noise: Optional[ArrayLike] = None,
        seed: int = 1,
        *,
        trajectory: bool = False,
    ) -> dict:
        """One experiment, as ``robopt simulate --json``: the commanded
        ``design`` drives the arm as built (``actual``, default the design;
        for a DH arm a dict may also set other parameters by name, e.g.
        ``{"a2": 0.41}``), under ``torque_noise`` (an array (steps, joints),
        N·m) or else the problem's disturbance drawn from ``seed``.

        Returns a dict: ``final_error_m``, ``final_q``, ``final_qd``,
        ``final_position`` (arrays), the designs, the disturbance; with
        ``trajectory=True`` also ``trajectory``, a dict of arrays by column
        (time, angles, rates, applied torques, end point; the last row, the
        final state, has no torque: NaN).
        """
        seed = _seed(seed)
        vector = self._vector(design, "design")
        actual_text = None
        if actual is not None:
            if isinstance(actual, Mapping) and self.kind == "dh":
                cells = []
                for key, value in actual.items():
                    if not isinstance(key, str) or not key or any(c in key for c in ",= "):
                        raise ValueError(f"actual: key {key!r}: must be a parameter's name (a2, m3, …)")
                    value = _number(value, f"actual[{key!r}]")
                    if not math.isfinite(value):
                        raise ValueError(f"actual: {key} = {value}: must be finite")
                    cells.append(f"{key}={value!r}")
                actual_text = ",".join(cells)
            else:
                actual_text = ",".join(repr(v) for v in self._vector(actual, "actual"))
        noise = None
        if torque_noise is not None:
            try:
                table = np.asarray(torque_noise, dtype=np.float64)
            except (TypeError, ValueError) as e:
                raise ValueError(f"torque_noise: not an array of numbers ({e})") from None
            want = (self.steps, self.joints)
            if table.shape != want:
                raise ValueError(
                    f"torque_noise: shape {table.shape}; the task needs {want}, one row per step "
                    f"(round(Tg/dt) = {self.steps}) and one column per joint (N·m)"
                )
            bad = np.argwhere(~np.isfinite(table))
            if len(bad):
                i, j = (int(x) for x in bad[0])
                raise ValueError(f"torque_noise[{i}, {j}] = {table[i, j]}: must be finite")
            noise = [float(v) for v in table.ravel()]
        text, csv = self._native.simulate(vector, seed, actual_text, noise, bool(trajectory))
        result = json.loads(text)
        for key in ("final_q", "final_qd", "final_position"):
            if key in result:
                result[key] = np.asarray(result[key], dtype=np.float64)
        if csv is not None:
            lines = csv.strip().splitlines()
            header = lines[0].split(",")
            rows = [[float(x) if x else math.nan for x in line.split(",")] for line in lines[1:]]
            table = np.array(rows, dtype=np.float64).reshape(-1, len(header))
            result["trajectory"] = {name: table[:, i].copy() for i, name in enumerate(header)}
        return result

    def verify(self, design: DesignLike, mc: int = 10000, seed: int = 1) -> dict:
        """The Monte Carlo check of a design, as ``robopt verify --json``:
        ``mc`` samples of the parameters ~ N(nominal, (tol/3)²), each with a
        fresh disturbance; the truth of the objective with its 95 % interval
        beside each estimator's cost."""
        seed = _seed(seed)
        mc = _whole(mc, "mc", 1, 10**8)
        vector = self._vector(design, "design")
        return json.loads(self._native.verify(vector, mc, seed))


class Result:
    """What :func:`run` found; :meth:`to_dict` is result.json's content."""

    __slots__ = ("_report", "_names")

    def __init__(self, report: dict) -> None:
        self._report = report
        self._names = list(report["best_design"].keys())

    @property
    def best_design(self) -> dict:
        """The best design by variable name."""
        return dict(self._report["best_design"])

    @property
    def best_vector(self) -> np.ndarray:
        """The best design as a vector, in the problem's variable order."""
        return np.array([self._report["best_design"][n] for n in self._names], dtype=np.float64)

    @property
    def best_cost(self) -> float:
        """Its cost (the objective's unit; the mean error in m by default)."""
        return float(self._report["best_cost_m"])

    @property
    def nof(self) -> int:
        """Candidates asked for, the initial population included."""
        return int(self._report["nof"])

    @property
    def generations(self) -> int:
        return int(self._report["generations"])

    @property
    def seed(self) -> int:
        return int(self._report["seed"])

    @property
    def optimizer(self) -> str:
        return str(self._report["optimizer"])

    @property
    def stopped(self) -> bool:
        """Whether the callback stopped the run before its budget was spent."""
        return bool(self._report.get("stopped_by_callback", False))

    @property
    def history(self) -> dict:
        """One entry per generation (0 the initial population), as arrays:
        ``generation``, ``best_cost``, ``mean_cost``, ``worst_cost``,
        ``feasible``, ``nof``."""
        rows = self._report["history"]
        def column(key: str, dtype: Any) -> np.ndarray:
            # JSON has no NaN: a generation without a feasible member is null.
            return np.array([math.nan if r[key] is None else r[key] for r in rows], dtype=dtype)

        return {
            "generation": column("generation", np.int64),
            "best_cost": column("best_cost_m", np.float64),
            "mean_cost": column("mean_cost_m", np.float64),
            "worst_cost": column("worst_cost_m", np.float64),
            "feasible": column("feasible", np.int64),
            "nof": column("nof", np.int64),
        }

    def to_dict(self) -> dict:
        """result.json's keys (those of ``robopt run``), and
        ``stopped_by_callback`` and ``threads``."""
        return json.loads(json.dumps(self._report))

    def __repr__(self) -> str:
        design = ", ".join(f"{k}={v:.6g}" for k, v in self.best_design.items())
        return f"robopt.Result({self.optimizer}, best_cost={self.best_cost:.6e}, nof={self.nof}, best_design={{{design}}})"


def run(
    problem: Problem,
    optimizer: Optional[str] = None,
    seed: int = 1,
    workers: Optional[int] = None,
    generations: Optional[int] = None,
    population: Optional[int] = None,
    nof: Optional[int] = None,
    settings: Optional[Mapping[str, Any]] = None,
    callback: Optional[Callable[[dict], Any]] = None,
) -> Result:
    """One optimisation, as ``robopt run`` does it, with the same numbers.

    ``optimizer`` is one of :func:`optimizers` (default the problem file's,
    else ``"de"``); the budget is ``generations`` after the initial
    ``population``, or ``nof`` evaluations (default the study's 2040).
    ``settings`` are the optimizer's own (as ``--setting KEY=VALUE``).

    ``callback(record)``, after every generation, gets a dict
    (``generation``, ``best_cost``, ``mean_cost``, ``worst_cost``,
    ``feasible``, ``nof``, ``best_design``); returning something true stops
    the run, which then returns what it found. Ctrl-C raises
    ``KeyboardInterrupt`` within a generation and leaves nothing running.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem = {problem!r}: must be a robopt.Problem")
    if callback is not None and not callable(callback):
        raise ValueError(f"callback = {callback!r}: must be callable")
    if optimizer is not None:
        optimizer = _text(optimizer, "optimizer")
    seed = _seed(seed)
    workers = _workers(workers)
    generations = None if generations is None else _whole(generations, "generations", 1, 2**32)
    population = None if population is None else _whole(population, "population", 1, 2**32)
    nof = None if nof is None else _whole(nof, "nof", 1, 2**63 - 1)
    settings_text = None
    if settings is not None:
        if not isinstance(settings, Mapping):
            raise ValueError(f"settings = {settings!r}: must be a dict of the optimizer's settings")
        try:
            settings_text = json.dumps(dict(settings), allow_nan=False, default=_json_default)
        except (TypeError, ValueError) as e:
            raise ValueError(f"settings: {e}") from None
    text = _robopt.run(
        problem._native,
        optimizer,
        seed,
        workers,
        population=population,
        generations=generations,
        nof=nof,
        settings=settings_text,
        callback=callback,
    )
    return Result(json.loads(text))
