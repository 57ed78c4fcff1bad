"""slipwatch from Python: runs, sweeps, a step API and Python detectors, in process.

Every result is parsed from the bytes the CLI writes: ``run()``'s ``summary`` is
``summary.json`` as a dict and its ``trace`` is ``trace.csv`` as a pandas DataFrame;
``sweep()`` and ``evaluate()`` give ``runs.csv`` as a DataFrame. ``overrides`` set
scenario keys by their dotted names, as ``[sweep.grid]`` does
(``{"filter.particles": 300}``). A ``path`` of ``None`` is the embedded default scenario.

Errors: :class:`ScenarioError` (the scenario does not load or validate; its message is
the CLI's ``file:line: key: message``) and :class:`RunError` (a run could not complete),
both :class:`SlipwatchError`.

See docs/PYTHON.md for the whole API.
"""

from __future__ import annotations

import io
import json
import multiprocessing
import os
import tempfile
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import pandas as pd

from . import _native
from ._native import RunError, ScenarioError, SlipwatchError

__all__ = [
    "RunError",
    "RunResult",
    "ScenarioError",
    "Sim",
    "SlipwatchError",
    "SweepResult",
    "check",
    "evaluate",
    "run",
    "sweep",
]

__version__ = _native.VERSION

PathLike = Union[str, "os.PathLike[str]", None]


def _path(path: PathLike) -> Optional[str]:
    return None if path is None else os.fspath(path)


def _overrides(overrides: Optional[Mapping[str, Any]]) -> Optional[str]:
    if not overrides:
        return None
    return json.dumps(dict(overrides))


def _csv(text: str) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(text))


def check(path: PathLike = None, overrides: Optional[Mapping[str, Any]] = None) -> list[str]:
    """Load and validate a scenario as ``slipwatch check`` does; returns its warnings.

    Raises :class:`ScenarioError` with every error, one ``file:line: key: message`` a line.
    """
    return list(_native.check(_path(path), _overrides(overrides)))


@dataclass
class RunResult:
    """A scored run: ``summary`` equals ``summary.json``, ``trace`` equals ``trace.csv``."""

    summary: dict
    trace_csv: str = field(repr=False)
    detector: str = ""

    @property
    def trace(self) -> pd.DataFrame:
        """The per-step trace (``trace.csv``) as a DataFrame."""
        return _csv(self.trace_csv)

    @property
    def events(self) -> list:
        """The run's events (detections, replans, halts …), as in ``summary.json``."""
        return list(self.summary.get("events", []))


def run(
    path: PathLike = None,
    seed: Optional[int] = None,
    overrides: Optional[Mapping[str, Any]] = None,
) -> RunResult:
    """Run a scenario as ``slipwatch run --frames none`` does, writing nothing."""
    summary, trace, detector = _native.run(_path(path), seed, _overrides(overrides))
    return RunResult(json.loads(summary), trace, detector)


@dataclass
class SweepResult:
    """A sweep: ``runs`` equals ``runs.csv``, ``summary`` equals ``summary.json``."""

    runs: pd.DataFrame
    summary: dict
    out: Optional[Path] = None


def sweep(
    path: PathLike,
    runs: int,
    jobs: Optional[int] = None,
    shard: Optional[str] = None,
    overrides: Optional[Mapping[str, Any]] = None,
    out: PathLike = None,
) -> SweepResult:
    """A Monte-Carlo sweep as ``slipwatch sweep`` runs it (``--runs``, ``--jobs``,
    ``--shard I/N``). Its files go to ``out`` when given (kept), else to a temporary
    folder that is removed."""
    if out is not None:
        summary = _native.sweep(_path(path), runs, os.fspath(out), jobs, shard, _overrides(overrides))
        return SweepResult(pd.read_csv(Path(out) / "runs.csv"), json.loads(summary), Path(out))
    with tempfile.TemporaryDirectory(prefix="slipwatch-sweep-") as tmp:
        dest = os.path.join(tmp, "sweep")
        summary = _native.sweep(_path(path), runs, dest, jobs, shard, _overrides(overrides))
        return SweepResult(pd.read_csv(os.path.join(dest, "runs.csv")), json.loads(summary))


class Sim:
    """One run stepped from Python.

    ``obs`` is what the robot has: ``step``, ``t``, ``encoders`` and ``commands``
    ([left, right] rad/s), ``effort`` (motor effort), ``measurement`` (the camera pose
    ``{"pose": [x, y, θ], "cov": 3×3}`` perception read from the frame's pixels, or
    ``None`` when the frame dropped), the robot's own ``filter`` (estimate, NIS, N_eff)
    and ``detector`` (score, alarm), and with ``frames=True`` the ``frame`` as a ``uint8``
    H×W×3 array (the frame's own buffer, no copy). ``info`` is ground truth (pose, velocity, wheel speeds, fault
    and floor state, contacts, torques): for evaluation, never for the policy.

    ``index`` makes the run sweep run ``index`` (its seed, fault and slip zones drawn as
    ``sweep`` draws them).
    """

    def __init__(
        self,
        path: PathLike = None,
        seed: Optional[int] = None,
        overrides: Optional[Mapping[str, Any]] = None,
        frames: bool = False,
        index: Optional[int] = None,
    ) -> None:
        self._args = (_path(path), seed, _overrides(overrides), bool(frames), index)
        self._session: Optional[Any] = None
        self.frames = bool(frames)
        self._new()

    def _new(self) -> None:
        self._session = _native.Session(*self._args)
        task = self._session.task()
        self.dt: float = task["dt"]
        self.duration: float = task["duration"]
        self.max_wheel_speed: float = task["max_wheel_speed"]
        self.start: list = list(task["start"])
        self.goal: list = list(task["goal"])
        self.goal_tolerance: float = task["goal_tolerance"]
        #: (width, height) of a camera frame, px.
        self.camera_size: tuple = tuple(task["camera"])
        #: The map's extent ``[min_x, min_y, max_x, max_y]``, m.
        self.bounds: list = list(task["bounds"])

    def reset(self) -> tuple[dict, dict]:
        """Start the run afresh (the same run: same seed, same draws); the step-0 ``obs``
        (no readings yet, no frame) and ``info``."""
        self._new()
        obs = {
            "step": 0,
            "t": 0.0,
            "encoders": [0.0, 0.0],
            "commands": [0.0, 0.0],
            "effort": [0.0, 0.0],
            "measurement": None,
            "filter": {"estimate": list(self.start), "nis": None, "n_eff": None},
            "detector": {"score": 0.0, "alarm": False},
        }
        if self.frames:
            obs["frame"] = None
        info = {"pose": list(self.start), "fault_active": False, "on_slippery_floor": False}
        return obs, info

    def step(self, command: Optional[Sequence[float]] = None) -> tuple[dict, dict]:
        """One control step. ``command=None`` lets the built-in planner and controller
        drive; otherwise wheel speeds ``[left, right]`` in rad/s."""
        if command is not None:
            command = (float(command[0]), float(command[1]))
        obs, info = self._session.step(command)
        return obs, info

    @property
    def over(self) -> bool:
        """The run has ended (goal reached and at rest, stopped for good, or ``duration``)."""
        return self._session.is_over()

    @property
    def steps(self) -> int:
        return self._session.steps()

    def route(self) -> list:
        """The route the robot set out on, ``[[x, y], …]``."""
        return self._session.route()

    def declare_fault(self, diagnosis: Optional[Mapping[str, Any]] = None) -> None:
        """Hand a fault detected in Python to the supervisor: acted on (halt, replan) at
        the next step and scored as a detection. ``diagnosis``
        (``{"kind": "slip", "wheel": "left", "confidence": 0.9}``) replaces the bank's."""
        self._session.declare_fault(None if diagnosis is None else json.dumps(dict(diagnosis)))

    def result(self) -> RunResult:
        """End the run where it stands and score it as ``run`` does."""
        summary, trace = self._session.finish()
        return RunResult(json.loads(summary), trace)


def _evaluate_one(
    path: Optional[str], factory: Callable[[], Any], index: int, overrides: Optional[str], per: Optional[int]
) -> str:
    return _native.evaluate_run(path, index, factory(), overrides, per)


def evaluate(
    path: PathLike,
    detector: Callable[[], Any],
    runs: Union[int, Sequence[int]],
    executor: Optional[Executor] = None,
    overrides: Optional[Mapping[str, Any]] = None,
    per_point: Optional[int] = None,
) -> pd.DataFrame:
    """Score a Python detector over the runs a sweep makes: row ``i`` has the seed, fault,
    slip zones and grid point of row ``i`` of ``slipwatch sweep``, and the result has the
    ``runs.csv`` columns.

    ``detector`` is a class (or any picklable callable) making a fresh detector per run:
    ``reset(hello)``, ``step(request) -> {"score", "alarm", "diagnosis"?}`` and optionally
    ``rearm(msg)``, with the external-detector protocol's messages as dicts. Its ``frames``
    attribute (``"none"``, ``"array"``: a numpy ``uint8`` H×W×3 array, ``"png"`` or ``"raw"``:
    the protocol's base64 frame) says what each request carries of the camera frame.

    ``runs``: a count, as ``sweep --runs``: runs per point of the scenario's ``[sweep.grid]``,
    so ``runs × points`` rows; or the row indices of such a sweep, which with a grid needs
    ``per_point`` (its ``--runs``). ``executor``: any ``concurrent.futures.Executor`` (a Dask
    client's ``get_executor()``, Ray's …); by default a process pool on every core. A run
    is a pure function of the scenario and its index, so the executor does not change the
    result.
    """
    p, o = _path(path), _overrides(overrides)
    header, points = _native.sweep_layout(p, o)
    if isinstance(runs, int):
        if runs < 1:
            raise ValueError(f"runs must be at least 1, not {runs}")
        indices, per = list(range(runs * points)), runs
    else:
        indices = [int(i) for i in runs]
        if per_point is None and points > 1:
            raise ValueError(
                f"the scenario's [sweep.grid] has {points} points: give per_point "
                "(the sweep's runs per point) with a list of row indices"
            )
        per = per_point
        total = None if per is None else per * points
        bad = [i for i in indices if i < 0 or (total is not None and i >= total)]
        if bad:
            rows = "are negative" if total is None else f"are outside the sweep's {total} rows"
            raise ValueError(f"row indices {bad} {rows}")
    own = executor is None
    if own:
        # Spawned, not forked: a fork of a process whose Rust thread pools are running
        # inherits pools without their threads.
        workers = max(1, min(len(indices), os.cpu_count() or 1))
        executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = [executor.submit(_evaluate_one, p, detector, i, o, per) for i in indices]
        rows = [f.result() for f in futures]
    finally:
        if own:
            executor.shutdown()
    return _csv(header + "".join(rows))
