"""robopt from Python: the robust cost of robot-arm designs and its optimisation."""

import os
from typing import Any, Callable, Literal, Mapping, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str
__all__: list

ArrayLike = Union[Sequence[float], Sequence[Sequence[float]], npt.NDArray[np.float64], Mapping[str, float]]
DesignLike = Union[Sequence[float], npt.NDArray[np.float64], Mapping[str, float]]

class RunError(RuntimeError):
    """A run, a cost or a check that failed after its input was accepted."""

def optimizers() -> list[str]:
    """The names `run` takes as `optimizer`: de, ga, jde, shade, lshade, cmaes."""

def tasks() -> list[str]:
    """The built-in tasks `Problem.from_task` takes (`paper:cubic-i` …)."""

class Problem:
    """A design problem: the arm, the task, the tolerances, the torque
    disturbance and the robust cost (the schema of a problem file)."""

    @classmethod
    def from_task(cls, name: str) -> "Problem":
        """A built-in task of the study, e.g. `"paper:cubic-i"`."""
    @classmethod
    def from_toml(cls, path: Union[str, "os.PathLike[str]"]) -> "Problem":
        """A problem file (TOML), as `robopt run --problem FILE` reads it."""
    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Problem":
        """A problem given as the TOML schema in a dict, checked as a file is."""
    def to_dict(self) -> dict[str, Any]:
        """The problem in its file's schema, every default filled in."""
    def with_robust(
        self,
        estimator: Optional[str] = None,
        samples: Optional[int] = None,
        replicates: Optional[int] = None,
        objective: Optional[str] = None,
        k: Optional[float] = None,
        q: Optional[float] = None,
    ) -> "Problem":
        """This problem with its `[robust]` section changed, as `--estimator` … `--q` change it."""
    @property
    def variable_names(self) -> list[str]:
        """The design variables, in the order of a design vector."""
    @property
    def units(self) -> list[str]: ...
    @property
    def bounds(self) -> npt.NDArray[np.float64]:
        """The search box: an array (D, 2) of [lower, upper] per variable."""
    @property
    def kind(self) -> str:
        """`"planar-2r"` or `"dh"`."""
    @property
    def label(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def steps(self) -> int:
        """Simulation steps of the task, round(Tg / dt)."""
    @property
    def joints(self) -> int: ...
    @property
    def simulations(self) -> int:
        """Simulations one cost takes (the estimator's runs × replicates)."""
    @property
    def robust(self) -> dict[str, Any]:
        """How a cost is made: estimator, samples, replicates, objective, unit."""
    @overload
    def cost(
        self,
        designs: ArrayLike,
        seed: int = 1,
        *,
        return_details: Literal[False] = False,
        workers: Optional[int] = None,
    ) -> Any:
        """The robust cost of each design (P, D) → (P,), or of one design (D,) → float;
        `inf` where infeasible or diverged. With `return_details=True`,
        `(costs, {"feasible", "diverged", "violation", "errors" (P, simulations), "nominal_error_m"})`."""
    @overload
    def cost(
        self,
        designs: ArrayLike,
        seed: int = 1,
        *,
        return_details: Literal[True],
        workers: Optional[int] = None,
    ) -> Tuple[Any, dict[str, Any]]: ...
    @overload
    def cost(
        self,
        designs: ArrayLike,
        seed: int = 1,
        *,
        return_details: bool,
        workers: Optional[int] = None,
    ) -> Any: ...
    def simulate(
        self,
        design: DesignLike,
        actual: Optional[DesignLike] = None,
        torque_noise: Optional[ArrayLike] = None,
        seed: int = 1,
        *,
        trajectory: bool = False,
    ) -> dict[str, Any]:
        """One experiment, as `robopt simulate --json`; `trajectory=True` adds
        the trajectory as a dict of arrays by column."""
    def verify(self, design: DesignLike, mc: int = 10000, seed: int = 1) -> dict[str, Any]:
        """The Monte Carlo check of a design, as `robopt verify --json`."""

class Result:
    """What `run` found; `to_dict()` is result.json's content."""

    @property
    def best_design(self) -> dict[str, float]:
        """The best design by variable name."""
    @property
    def best_vector(self) -> npt.NDArray[np.float64]:
        """The best design in the problem's variable order."""
    @property
    def best_cost(self) -> float: ...
    @property
    def nof(self) -> int: ...
    @property
    def generations(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def optimizer(self) -> str: ...
    @property
    def stopped(self) -> bool:
        """Whether the callback stopped the run before its budget was spent."""
    @property
    def history(self) -> dict[str, npt.NDArray[Any]]:
        """Per generation: generation, best_cost, mean_cost, worst_cost, feasible, nof."""
    def to_dict(self) -> dict[str, Any]: ...

def run(
    problem: Problem,
    optimizer: Optional[str] = None,
    seed: int = 1,
    workers: Optional[int] = None,
    generations: Optional[int] = None,
    population: Optional[int] = None,
    nof: Optional[int] = None,
    settings: Optional[Mapping[str, Any]] = None,
    callback: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> Result:
    """One optimisation, as `robopt run` does it, with the same numbers; a
    callback returning something true stops it; Ctrl-C raises KeyboardInterrupt."""
