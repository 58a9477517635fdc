"""The native half of robopt (PyO3); use the `robopt` package's API instead."""

from typing import Any, Callable, Optional

__version__: str

class RunError(RuntimeError): ...

class NativeProblem:
    @staticmethod
    def from_task(name: str) -> "NativeProblem": ...
    @staticmethod
    def from_toml(path: str) -> "NativeProblem": ...
    @staticmethod
    def from_json(text: str) -> "NativeProblem": ...
    def to_json(self) -> str: ...
    label: str
    source: str
    kind: str
    steps: int
    joints: int
    deterministic: bool
    simulations: int
    def variables(self) -> list[tuple[str, str, float, float]]: ...
    def robust_json(self) -> str: ...
    def with_robust(
        self,
        estimator: Optional[str] = None,
        samples: Optional[int] = None,
        replicates: Optional[int] = None,
        objective: Optional[str] = None,
        k: Optional[float] = None,
        q: Optional[float] = None,
    ) -> "NativeProblem": ...
    def cost(self, designs: bytes, rows: int, seed: int, workers: int, details: bool) -> tuple[bytearray, ...]: ...
    def simulate(
        self,
        design: list[float],
        seed: int,
        actual: Optional[str] = None,
        torque_noise: Optional[list[float]] = None,
        trajectory: bool = False,
    ) -> tuple[str, Optional[str]]: ...
    def verify(self, design: list[float], mc: int, seed: int) -> str: ...

def run(
    problem: NativeProblem,
    optimizer: Optional[str],
    seed: int,
    workers: int,
    population: Optional[int] = None,
    generations: Optional[int] = None,
    nof: Optional[int] = None,
    settings: Optional[str] = None,
    callback: Optional[Callable[[dict[str, Any]], Any]] = None,
) -> str: ...
def optimizers() -> list[str]: ...
def tasks() -> list[str]: ...
