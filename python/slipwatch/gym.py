"""A Gymnasium environment: drive the robot to its goal over a floor that may slip.

Importing this module registers ``slipwatch/SlipNav-v0``::

    import gymnasium as gym
    import slipwatch.gym  # registers the environment
    env = gym.make("slipwatch/SlipNav-v0", observation="state")  # or "frame"

- **Action**: wheel speeds ``[left, right]`` in rad/s, a ``Box`` within
  ``±max_wheel_speed`` of the scenario's robot.
- **Observation** ``"state"``: a ``Dict`` of what the robot has — ``encoders`` (rad/s),
  ``pose`` (the camera's pose measurement [x, y, θ], read from the frame's pixels; held
  from the last frame when one drops, with ``measured`` 0), and ``goal`` [x, y].
  ``"frame"``: the camera frame itself, ``uint8`` H×W×3.
- **Reward**: progress towards the goal (m, ×10) minus 0.01 a step, minus 1 for a new
  wall contact; +10 on reaching the goal.
- **Episode**: terminated at the goal (within ``goal_tolerance``), at a collision or when
  the supervisor halts the robot (its detector's alarm under ``on_fault = "halt"``);
  truncated at ``duration``. Each episode is a sweep run: its fault and its random slip
  zones (``[sweep] zones``; the registered environment turns them on) are drawn from the
  episode's index, which ``reset(seed=…)`` draws from the seeded generator, so the same
  seed gives the same episode bit for bit. Ground truth (true pose, fault and floor
  state, contacts) is in ``info`` only.

``reset`` takes one standing step (wheels commanded to 0) so the first observation has a
camera frame.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import PathLike, Sim

#: Overrides of the registered environment: random slip zones every episode.
ZONES_ON = {"sweep.zones": {}}

PROGRESS_GAIN = 10.0
STEP_COST = 0.01
CONTACT_COST = 1.0
GOAL_BONUS = 10.0


class SlipNavEnv(gym.Env):
    """See the module documentation."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: PathLike = None,
        observation: str = "state",
        overrides: Optional[Mapping[str, Any]] = None,
        render_mode: Optional[str] = None,
    ) -> None:
        if observation not in ("state", "frame"):
            raise ValueError(f'observation must be "state" or "frame", not {observation!r}')
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not supported (rgb_array)")
        self.scenario = scenario
        self.observation = observation
        self.overrides = dict(ZONES_ON if overrides is None else overrides)
        self.render_mode = render_mode
        self._frames = observation == "frame" or render_mode == "rgb_array"
        probe = Sim(scenario, overrides=self.overrides, index=0)
        vmax = float(probe.max_wheel_speed)
        self.dt, self.duration = probe.dt, probe.duration
        w, h = probe.camera_size
        self.action_space = spaces.Box(-vmax, vmax, shape=(2,), dtype=np.float32)
        if observation == "frame":
            self.observation_space = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
        else:
            inf = np.inf
            self.observation_space = spaces.Dict(
                {
                    "encoders": spaces.Box(-inf, inf, shape=(2,), dtype=np.float32),
                    "pose": spaces.Box(-inf, inf, shape=(3,), dtype=np.float32),
                    "measured": spaces.Discrete(2),
                    "goal": spaces.Box(-inf, inf, shape=(2,), dtype=np.float32),
                }
            )
        self._sim: Optional[Sim] = None
        self._last_frame: Optional[np.ndarray] = None

    def _obs(self, obs: dict) -> Any:
        if obs.get("frame") is not None:
            self._last_frame = obs["frame"]
        if self.observation == "frame":
            if self._last_frame is None:
                return np.zeros(self.observation_space.shape, dtype=np.uint8)
            return self._last_frame
        z = obs["measurement"]
        if z is not None:
            self._pose = np.asarray(z["pose"], dtype=np.float32)
        return {
            "encoders": np.asarray(obs["encoders"], dtype=np.float32),
            "pose": self._pose.copy(),
            "measured": int(z is not None),
            "goal": self._goal.copy(),
        }

    def _distance(self, info: dict) -> float:
        x, y = info["pose"][0], info["pose"][1]
        return math.hypot(self._goal_xy[0] - x, self._goal_xy[1] - y)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        index = int(self.np_random.integers(0, 2**62))
        self._sim = Sim(self.scenario, overrides=self.overrides, frames=self._frames, index=index)
        self._sim.reset()
        self._goal_xy = list(self._sim.goal)
        self._goal = np.asarray(self._goal_xy, dtype=np.float32)
        self._pose = np.asarray(self._sim.start, dtype=np.float32)
        self._last_frame = None
        obs, info = self._sim.step([0.0, 0.0])
        self._dist = self._distance(info)
        self._contacts = info["contacts"]
        info = dict(info, index=index)
        return self._obs(obs), info

    def step(self, action):
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        a = np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)
        obs, info = self._sim.step([float(a[0]), float(a[1])])
        dist = self._distance(info)
        reward = PROGRESS_GAIN * (self._dist - dist) - STEP_COST
        self._dist = dist
        hit = info["contacts"] > self._contacts
        self._contacts = info["contacts"]
        if hit:
            reward -= CONTACT_COST
        at_goal = dist <= self._sim.goal_tolerance
        if at_goal:
            reward += GOAL_BONUS
        over = self._sim.over
        timed_out = over and self._sim.steps * self.dt >= self.duration - 1e-9
        halted = over and not timed_out and not at_goal
        terminated = bool(at_goal or hit or halted)
        truncated = bool(timed_out and not terminated)
        info = dict(info, halted=halted, at_goal=at_goal)
        return self._obs(obs), float(reward), terminated, truncated, info

    def render(self):
        return self._last_frame

    def close(self):
        self._sim = None


def _register() -> None:
    if "slipwatch/SlipNav-v0" not in gym.registry:
        gym.register(id="slipwatch/SlipNav-v0", entry_point="slipwatch.gym:SlipNavEnv")


_register()
