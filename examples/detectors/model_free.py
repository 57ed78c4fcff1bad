#!/usr/bin/env python3
"""A model-free detector: it learns how this robot moves from fault-free runs.

It never reads the kinematic model (Eq. 1) or the robot's parameters (``hello.robot`` is
ignored). From fault-free runs it fits, by least squares, two linear maps from what the
robot reads to what it then observes:

- camera motion: the step's displacement of the camera pose, in the frame of the previous
  camera pose (forward, lateral, turn), on [1, encoders, commands];
- motor effort: each wheel's effort on [1, encoders, encoder change, command - encoder].

Each residual is scaled by its spread on the training runs; the anomaly statistic is their
sum of squares, and a CUSUM on it (drift and alarm level also taken from the training runs)
raises the alarm. A slip shows as camera motion the encoders did not predict, a weak motor
as effort the motion did not need.

Three modes:

    model_free.py --record DIR       a detector that never alarms and writes each run's
                                     rows to DIR/run-<seed>.jsonl (run it on fault-free runs)
    model_free.py --fit DIR --out M  fit the model M (JSON) from those rows (not a detector)
    model_free.py --model M          the detector; refuses a run whose seed it trained on

Standard library only.
"""

import json
import math
import os
import sys

from detector_io import arg, serve

CAMERA = ("forward", "lateral", "turn")
EFFORT = ("effort_left", "effort_right")
# The per-step statistic is capped at this many drifts.
CAP_DRIFTS = 10.0


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


def features(prev, msg):
    """(camera features, camera targets, effort features, effort targets) of a step, or
    None without two consecutive camera poses."""
    z0, z1 = prev["measurement"], msg["measurement"]
    if z0 is None or z1 is None:
        return None
    (x0, y0, t0), (x1, y1, t1) = z0["pose"], z1["pose"]
    dx, dy = x1 - x0, y1 - y0
    c, s = math.cos(t0), math.sin(t0)
    cam_y = [c * dx + s * dy, -s * dx + c * dy, wrap(t1 - t0)]
    enc, cmd = msg["encoders"], msg["commands"]
    cam_x = [1.0, enc[0], enc[1], cmd[0], cmd[1]]
    d = [enc[0] - prev["encoders"][0], enc[1] - prev["encoders"][1]]
    eff_x = [1.0, enc[0], enc[1], d[0], d[1], cmd[0] - enc[0], cmd[1] - enc[1]]
    return cam_x, cam_y, eff_x, list(msg["effort"])


def solve(a, b):
    """Solve a x = b (Gaussian elimination, partial pivoting)."""
    n = len(b)
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        m[col], m[piv] = m[piv], m[col]
        p = m[col][col]
        if abs(p) < 1e-300:
            raise ValueError("singular normal equations: too little training data")
        for r in range(n):
            if r != col:
                f = m[r][col] / p
                for k in range(col, n + 1):
                    m[r][k] -= f * m[col][k]
    return [m[i][n] / m[i][i] for i in range(n)]


def least_squares(xs, ys):
    """Coefficients (one list per target) of ys ~ xs, with a tiny ridge."""
    n = len(xs[0])
    ata = [[sum(x[i] * x[j] for x in xs) + (1e-9 if i == j else 0.0) for j in range(n)]
           for i in range(n)]
    return [solve(ata, [sum(x[i] * y[t] for x, y in zip(xs, ys)) for i in range(n)])
            for t in range(len(ys[0]))]


def predict(coef, x):
    return [sum(c * v for c, v in zip(row, x)) for row in coef]


def statistic(model, row, cap=math.inf):
    """Sum of squared scaled residuals, at most ``cap``."""
    cam_x, cam_y, eff_x, eff_y = row
    r = [y - p for y, p in zip(cam_y, predict(model["camera"], cam_x))]
    r += [y - p for y, p in zip(eff_y, predict(model["effort"], eff_x))]
    return min(sum((v / s) ** 2 for v, s in zip(r, model["sigma"])), cap)


def fit(folder, out):
    runs, seeds = [], []
    for name in sorted(os.listdir(folder)):
        if name.startswith("run-") and name.endswith(".jsonl"):
            with open(os.path.join(folder, name)) as f:
                runs.append([json.loads(line) for line in f if line.strip()])
            seeds.append(int(name[4:-6]))
    rows = [r for run in runs for r in run]
    if len(rows) < 100:
        sys.exit(f"{folder}: {len(rows)} training rows; record more fault-free runs")
    model = {
        "camera": least_squares([r[0] for r in rows], [r[1] for r in rows]),
        "effort": least_squares([r[2] for r in rows], [r[3] for r in rows]),
    }
    res = []
    for r in rows:
        res.append([y - p for y, p in zip(r[1], predict(model["camera"], r[0]))]
                   + [y - p for y, p in zip(r[3], predict(model["effort"], r[2]))])
    model["sigma"] = [max(math.sqrt(sum(v[i] ** 2 for v in res) / len(res)), 1e-12)
                      for i in range(len(res[0]))]
    mean = sum(statistic(model, r) for r in rows) / len(rows)
    drift = 2.0 * mean
    # One step can be far off (the last, braking hard at the goal): a step adds at most
    # CAP_DRIFTS drifts, so only evidence that persists crosses h.
    cap = CAP_DRIFTS * drift
    stats = [[statistic(model, r, cap) for r in run] for run in runs]
    worst = 0.0
    for run in stats:
        g = 0.0
        for s in run:
            g = max(g + s - drift, 0.0)
            worst = max(worst, g)
    model.update(drift=drift, cap=cap, h=2.0 * worst + drift, trained_seeds=seeds,
                 runs=len(runs), rows=len(rows), mean_statistic=mean)
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(model, f, indent=1)
    os.replace(tmp, out)
    print(f"fitted on {len(runs)} runs, {len(rows)} steps: residual sigma "
          + ", ".join(f"{n} {s:.3g}" for n, s in zip(CAMERA + EFFORT, model["sigma"]))
          + f"; drift {drift:.3g}, cap {cap:.3g}, h {model['h']:.3g}")


class Recorder:
    """Never alarms; keeps the rows of a fault-free run."""

    def __init__(self, folder):
        self.folder, self.rows, self.prev = folder, [], None

    def hello(self, msg):
        self.seed = msg["seed"]

    def rearm(self, msg):
        pass

    def step(self, msg):
        row = features(self.prev, msg) if self.prev else None
        if row:
            self.rows.append(row)
        self.prev = msg
        return {"score": 0.0, "alarm": False}

    def bye(self, msg):
        path = os.path.join(self.folder, f"run-{self.seed}.jsonl")
        with open(path + ".tmp", "w") as f:
            for r in self.rows:
                f.write(json.dumps(r) + "\n")
        os.replace(path + ".tmp", path)


class ModelFree:
    def __init__(self, path):
        with open(path) as f:
            self.model = json.load(f)

    def hello(self, msg):
        if msg["seed"] in self.model["trained_seeds"]:
            raise SystemExit(f"seed {msg['seed']} was a training run: evaluate on others")
        self.prev = None
        self.reset(msg.get("warmup_steps", 20))

    def reset(self, warmup):
        self.warmup, self.steps, self.g, self.alarm = warmup, 0, 0.0, False

    def rearm(self, msg):
        self.reset(msg["warmup_steps"])

    def step(self, msg):
        self.steps += 1
        row = features(self.prev, msg) if self.prev else None
        self.prev = msg
        if row and self.steps > self.warmup:
            s = statistic(self.model, row, self.model["cap"])
            self.g = max(self.g + s - self.model["drift"], 0.0)
            if self.g > self.model["h"]:
                self.alarm = True
        return {"score": self.g, "alarm": self.alarm}


if __name__ == "__main__":
    if "--fit" in sys.argv:
        fit(arg("fit", None, str), arg("out", "model_free.json", str))
    elif "--record" in sys.argv:
        folder = arg("record", None, str)
        os.makedirs(folder, exist_ok=True)
        serve(Recorder(folder), name="model_free.py (recording)")
    else:
        serve(ModelFree(arg("model", "model_free.json", str)), name="model_free.py")
