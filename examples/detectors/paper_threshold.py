#!/usr/bin/env python3
"""The paper's detector as an external one: |estimate - camera position| > 2 m.

Jawahar & Pinciroli, section IV-B: the absolute error between the particle filter's
estimate and the camera's pose against a fixed threshold Err_Thresh = 2 m (``--threshold``
or ``detector.threshold`` to change it). On a step where the filter re-seeded its cloud on
the measurement, the prediction it held before is compared instead, so a re-seed cannot
hide the error. No alarm during the warm-up; a step without a measurement the filter used
holds the score; the alarm latches until a ``rearm``.

Unlike the built-in ``threshold`` kind this is the paper's test alone: no wheel-loop test
runs beside it, so a weak motor under an encoder-driven filter goes unseen, as in the paper.
"""

import math

from detector_io import arg, serve


class PaperThreshold:
    def __init__(self):
        self.threshold = arg("threshold", None)

    def hello(self, msg):
        if self.threshold is None:
            self.threshold = msg.get("threshold") or 2.0
        self.reset(msg.get("warmup_steps", 20))

    def reset(self, warmup):
        self.warmup, self.steps, self.score, self.alarm = warmup, 0, 0.0, False

    def rearm(self, msg):
        self.reset(msg["warmup_steps"])

    def step(self, msg):
        self.steps += 1
        z, f = msg["measurement"], msg["filter"]
        held = z is None or f["nis"] is None
        if not held:
            est = f["predicted"] if f["reseeded"] else f["estimate"]
            self.score = math.hypot(est[0] - z["pose"][0], est[1] - z["pose"][1])
        if self.steps > self.warmup and not held and self.score > self.threshold:
            self.alarm = True
        return {"score": self.score, "alarm": self.alarm}


if __name__ == "__main__":
    serve(PaperThreshold(), name="paper_threshold.py")
