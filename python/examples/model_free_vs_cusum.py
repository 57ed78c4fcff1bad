"""Fit the model-free example detector on fault-free runs, then score it against the
built-in CUSUM over the same sweep draws — a notebook as a plain script.

    python python/examples/model_free_vs_cusum.py [--runs 20] [--train 10] [--plot out.png]

The model-free detector (examples/detectors/model_free.py) never reads the kinematic
model: it learns, by least squares, how this robot's camera pose moves and how much motor
effort it takes given its encoders and commands, from fault-free runs only. Its classes
speak the external-detector protocol, which is what `slipwatch.evaluate` hands a Python
detector, so the very same classes run in process here.

1. Record: the recorder detector (never alarms) over `--train` fault-free runs of the
   clean route (tests/scenarios/clean.toml, every drawn fault turned off by an override),
   as docs/PLUGINS.md trains it.
2. Fit: the example's own `fit` (residual spreads, CUSUM drift and alarm level).
3. Score: the fitted detector through `evaluate()` and the built-in CUSUM through
   `sweep()`, over sweep runs 0 … `--runs`−1 of the embedded default scenario: the same
   seeds, faults and zones. One DataFrame row per detector; a latency plot.
"""

import argparse
import functools
import os
import sys
import tempfile
from pathlib import Path

import pandas as pd

import slipwatch

ROOT = Path(__file__).resolve().parents[2]
DETECTORS = ROOT / "examples" / "detectors"
CLEAN = ROOT / "tests" / "scenarios" / "clean.toml"
sys.path.insert(0, str(DETECTORS))
import model_free  # noqa: E402  (examples/detectors/model_free.py)

#: Fault-free training runs: no drawn fault (the clean route has no slippery floor).
FAULT_FREE = {"sweep.fault_free_fraction": 1.0}


def table(runs: pd.DataFrame) -> dict:
    """Detection figures of one detector's runs.csv rows."""
    # A fault is an injected one or a slippery floor met on the way (onset set either way).
    faulty = runs[runs["onset"].notna()]
    detected = faulty["detection"].notna() & ~faulty["false_alarm"].astype(bool) & ~faulty["missed"].astype(bool)
    return {
        "runs": len(runs),
        "faulty": len(faulty),
        "detected": int(detected.sum()),
        "missed": int(faulty["missed"].sum()),
        "false_alarms": int(runs["false_alarm"].sum()),
        "median_latency_steps": faulty.loc[detected, "latency"].median(),
        "goal_reached": int(runs["goal_reached"].sum()),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--train", type=int, default=30)
    ap.add_argument("--plot", default=None, help="write the latency plot here (needs matplotlib)")
    o = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="slipwatch-model-free-") as tmp:
        rows = os.path.join(tmp, "rows")
        os.makedirs(rows)
        recorder = functools.partial(model_free.Recorder, rows)
        slipwatch.evaluate(CLEAN, recorder, o.train, overrides=FAULT_FREE)
        model = os.path.join(tmp, "model.json")
        model_free.fit(rows, model)
        learned = slipwatch.evaluate(None, functools.partial(model_free.ModelFree, model), o.runs)

    cusum = slipwatch.sweep(None, runs=o.runs).runs
    summary = pd.DataFrame([table(learned), table(cusum)], index=["model-free", "cusum (built-in)"])
    print(summary.to_string())
    both = pd.DataFrame(
        {
            "fault": cusum["fault"],
            "cusum": cusum["latency"],
            "model-free": learned["latency"],
        }
    )
    print()
    print(both.to_string())

    if o.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ax = both.dropna(how="all", subset=["cusum", "model-free"]).plot.bar(
            y=["cusum", "model-free"], figsize=(8, 3.5), rot=0
        )
        ax.set_xlabel("sweep run")
        ax.set_ylabel("detection latency, steps")
        ax.set_title("detection latency per run (missing bar: no detection)")
        plt.tight_layout()
        plt.savefig(o.plot, dpi=100)
        print(f"plot: {o.plot}")


if __name__ == "__main__":
    main()
