"""Type stubs of the compiled bindings (python/src/lib.rs); use the `slipwatch` package."""

from typing import Any, Optional

VERSION: str

class SlipwatchError(Exception):
    """Base of slipwatch's errors."""

class ScenarioError(SlipwatchError):
    """A scenario that does not load or validate (the CLI's file:line: key: message)."""

class RunError(SlipwatchError):
    """A run or sweep that could not complete."""

def check(path: Optional[str] = None, overrides: Optional[str] = None) -> list[str]: ...
def run(
    path: Optional[str] = None, seed: Optional[int] = None, overrides: Optional[str] = None
) -> tuple[str, str, str]: ...
def sweep(
    path: Optional[str],
    runs: int,
    out: str,
    jobs: Optional[int] = None,
    shard: Optional[str] = None,
    overrides: Optional[str] = None,
) -> str: ...
def sweep_layout(path: Optional[str] = None, overrides: Optional[str] = None) -> tuple[str, int]: ...
def evaluate_run(
    path: Optional[str], index: int, detector: Any, overrides: Optional[str] = None, per: Optional[int] = None
) -> str: ...
def rust_steps(
    path: Optional[str] = None, seed: Optional[int] = None, overrides: Optional[str] = None, frames: bool = False, cpu: bool = False
) -> tuple[int, float]: ...

class Session:
    def __init__(
        self,
        path: Optional[str] = None,
        seed: Optional[int] = None,
        overrides: Optional[str] = None,
        frames: bool = False,
        index: Optional[int] = None,
    ) -> None: ...
    def step(self, command: Optional[tuple[float, float]] = None) -> tuple[dict[str, Any], dict[str, Any]]: ...
    def is_over(self) -> bool: ...
    def steps(self) -> int: ...
    def declare_fault(self, diagnosis: Optional[str] = None) -> None: ...
    def finish(self) -> tuple[str, str]: ...
    def task(self) -> dict[str, Any]: ...
    def route(self) -> list[list[float]]: ...
