"""A Gymnasium environment: drive the robot to its goal over a floor that may slip.

Importing this module registers ``slipwatch/SlipNav-v0``::

    import gymnasium as gym
    import slipwatch.gym  # registers the environment
    env = gym.make("slipwatch/SlipNav-v0", observation="state")  # or "frame"

- **Action**: wheel speeds ``[left, right]`` as fractions of the robot's
  ``max_wheel_speed``: a ``Box(-1, 1, (2,))``, clipped to it; the wheels are commanded
  ``action × max_wheel_speed`` rad/s.
- **Observation** ``"state"``: a ``Dict`` of what the robot has — ``encoders`` (rad/s,
  within ±``ENCODER_RANGE``·``max_wheel_speed``), ``effort`` (motor effort, torque command
  over ``max_torque``, within ±1), ``pose`` (the camera's pose measurement [x, y, θ], read
  from the frame's pixels, within the map's extent and θ in [−π, π]; held from the last
  frame when one drops, with ``measured`` 0), and ``goal`` [x, y] (within the map). Every
  bound is finite and a reading outside its bound is clipped to it.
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

#: Encoder readings are bounded by this many times ``max_wheel_speed``: the wheel loop holds
#: a wheel within ``max_wheel_speed``, but an encoder fault (gain, bias) or a wheel spun by
#: the floor reads beyond it; such a reading is clipped.
ENCODER_RANGE = 2.0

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
        #: rad/s of a full action: wheel speeds are ``action × max_wheel_speed``.
        self.max_wheel_speed = vmax
        # Normalised, as RL libraries expect (and check_env asks for).
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        x0, y0, x1, y1 = (float(b) for b in probe.bounds)
        self._extent = (x0, y0, x1, y1)
        if observation == "frame":
            self.observation_space = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
        else:
            # Finite bounds, each from the scenario: a reading outside is clipped to them.
            self._enc_max = ENCODER_RANGE * vmax
            e = self._enc_max
            pose_lo = np.array([x0, y0, -math.pi], dtype=np.float32)
            pose_hi = np.array([x1, y1, math.pi], dtype=np.float32)
            self.observation_space = spaces.Dict(
                {
                    "encoders": spaces.Box(-e, e, shape=(2,), dtype=np.float32),
                    "effort": spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32),
                    "pose": spaces.Box(pose_lo, pose_hi, dtype=np.float32),
                    "measured": spaces.Discrete(2),
                    "goal": spaces.Box(pose_lo[:2], pose_hi[:2], dtype=np.float32),
                }
            )
        self._sim: Optional[Sim] = None
        self._last_frame: Optional[np.ndarray] = None

    def _obs(self, obs: dict) -> Any:
        # Plain float arithmetic, not np.clip: a ufunc call on a 2-vector costs ~10 µs,
        # several times this whole function (docs/PYTHON.md#speed).
        frame = obs.get("frame")
        if frame is not None:
            self._last_frame = frame
        if self.observation == "frame":
            if frame is not None:
                return frame  # the step's own array, handed over without a copy
            # A dropped frame: the last one again, as a new array (observations share nothing).
            if self._last_frame is None:
                return np.zeros(self.observation_space.shape, dtype=np.uint8)
            return self._last_frame.copy()
        z = obs["measurement"]
        if z is not None:
            self._pose = self._held_pose(*z["pose"])
        e = self._enc_max
        (el, er), (fl, fr) = obs["encoders"], obs["effort"]
        return {
            "encoders": np.array([min(max(el, -e), e), min(max(er, -e), e)], dtype=np.float32),
            "effort": np.array([min(max(fl, -1.0), 1.0), min(max(fr, -1.0), 1.0)], dtype=np.float32),
            "pose": self._pose.copy(),
            "measured": int(z is not None),
            "goal": self._goal.copy(),
        }

    def _held_pose(self, x: float, y: float, th: float) -> np.ndarray:
        """[x, y] within the map's extent, θ wrapped to [−π, π]."""
        x0, y0, x1, y1 = self._extent
        return np.array(
            [min(max(x, x0), x1), min(max(y, y0), y1), math.remainder(th, math.tau)], dtype=np.float32
        )

    def _distance(self, info: dict) -> float:
        x, y = info["pose"][0], info["pose"][1]
        return math.hypot(self._goal_xy[0] - x, self._goal_xy[1] - y)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        index = int(self.np_random.integers(0, 2**62))
        self._sim = Sim(self.scenario, overrides=self.overrides, frames=self._frames, index=index)
        self._sim.reset()
        # The native step itself: the gym step runs it a thousand times a second.
        session = self._sim._session
        self._native_step, self._is_over, self._steps = session.step, session.is_over, session.steps
        self._goal_tol = self._sim.goal_tolerance
        self._goal_xy = list(self._sim.goal)
        self._goal = np.asarray(self._goal_xy, dtype=np.float32)
        self._pose = self._held_pose(*self._sim.start)
        self._last_frame = None
        obs, info = self._native_step((0.0, 0.0))
        self._dist = self._distance(info)
        self._contacts = info["contacts"]
        info["index"] = index
        return self._obs(obs), info

    def step(self, action):
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        vmax = self.max_wheel_speed
        left = min(max(float(action[0]), -1.0), 1.0) * vmax
        right = min(max(float(action[1]), -1.0), 1.0) * vmax
        obs, info = self._native_step((left, right))
        dist = self._distance(info)
        reward = PROGRESS_GAIN * (self._dist - dist) - STEP_COST
        self._dist = dist
        contacts = info["contacts"]
        hit = contacts > self._contacts
        self._contacts = contacts
        if hit:
            reward -= CONTACT_COST
        at_goal = dist <= self._goal_tol
        if at_goal:
            reward += GOAL_BONUS
        over = self._is_over()
        timed_out = over and self._steps() * self.dt >= self.duration - 1e-9
        halted = over and not timed_out and not at_goal
        terminated = at_goal or hit or halted
        truncated = timed_out and not terminated
        info["halted"] = halted
        info["at_goal"] = at_goal
        return self._obs(obs), float(reward), terminated, truncated, info

    def render(self):
        return self._last_frame

    def close(self):
        self._sim = None


def _register() -> None:
    if "slipwatch/SlipNav-v0" not in gym.registry:
        gym.register(id="slipwatch/SlipNav-v0", entry_point="slipwatch.gym:SlipNavEnv")


_register()
