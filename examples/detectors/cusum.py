#!/usr/bin/env python3
"""slipwatch's built-in ``cusum`` detector as an external one, every rule of it.

- Camera test: Page's CUSUM on the filter's NIS, g = max(0, g + NIS - drift), alarm when
  g > h (defaults drift 6, h 30; ``--drift``, ``--h``, or ``detector.threshold`` for h).
- Wheel-loop test beside it: the same CUSUM on ``loop_nis`` (drift 6, h 60), which sees a
  weak motor the camera cannot.
- Warm-up: no alarm during the first ``warmup_steps`` steps (from ``hello``; from ``rearm``
  after a replan); the camera CUSUM does not accumulate then, the loop CUSUM holds.
- Missing data: a step whose measurement the filter did not use (``filter.nis`` null)
  holds the camera score; it cannot raise the camera alarm.
- Latching: once raised the alarm stays raised, until a ``rearm`` starts afresh.

The arithmetic is the built-in's, in IEEE doubles, so the alarms are bit-identical.
"""

from detector_io import arg, serve

LOOP_DRIFT = 6.0
LOOP_H = 60.0


class Cusum:
    def __init__(self):
        self.drift = arg("drift", 6.0)
        self.h = arg("h", None)
        self.warmup = 20

    def hello(self, msg):
        if self.h is None:
            self.h = msg.get("threshold") or 30.0
        self.reset(msg.get("warmup_steps", 20))

    def reset(self, warmup):
        self.warmup = warmup
        self.steps = 0
        self.g = 0.0
        self.score = 0.0
        self.loop_g = 0.0
        self.alarm = False

    def rearm(self, msg):
        self.reset(msg["warmup_steps"])

    def step(self, msg):
        self.steps += 1
        warmup = self.steps <= self.warmup
        nis = msg["filter"]["nis"]
        held = msg["measurement"] is None or nis is None
        if not held:
            if not warmup:
                self.g = max(self.g + nis - self.drift, 0.0)
            self.score = 0.0 if warmup else self.g
        loop = msg.get("loop_nis")
        if loop is not None and not warmup:
            self.loop_g = max(self.loop_g + loop - LOOP_DRIFT, 0.0)
        camera = not held and self.score > self.h
        by_loop = not camera and self.loop_g > LOOP_H
        if not warmup and not self.alarm and (camera or by_loop):
            self.alarm = True
        return {"score": self.score, "alarm": self.alarm}


if __name__ == "__main__":
    serve(Cusum(), name="cusum.py")
