"""What a step costs from Python: the Python step API and the Gymnasium environment
against the same session stepped from Rust, and `run()` against the CLI.

    python python/benchmarks/step_cost.py [--scenario FILE] [--repeat N] [--cli PATH] [--clock cpu]

Each figure is the median of `--repeat` whole runs (the default scenario to its end; 600
environment steps), the variants taking turns:

- rust: `Session::step` in a Rust loop (`_native.rust_steps`), the baseline, without and
  with whole frames kept (without, frames are rendered only where perception reads them);
- Sim.step, and Sim.step with frames (each step's camera frame as a numpy array), each
  against the Rust loop of its kind;
- SlipNav-v0 steps/s with the camera-pose observation and with the frame observation
  (each `env.step` is a control step: physics, the frame rendered and perception from
  its pixels, the filter, the detector);
- run() against `slipwatch run --frames none` (the CLI also writes its plots).

`--clock cpu` times the steps by the thread's CPU time (`time.thread_time`) instead of the
wall clock: on a host whose other jobs take the cores, the wall clock counts the time the
process waited for a core, the CPU clock does not (contention for caches still shows).
The Rust loop times its steps itself, by the same clock (loading and planning left out).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import slipwatch
from slipwatch import _native


CLOCK = time.perf_counter


def rust_rate_steps(path, frames):
    return _native.rust_steps(path, frames=frames, cpu=CLOCK is time.thread_time)


def sim_steps(path, frames):
    sim = slipwatch.Sim(path, frames=frames)
    sim.reset()
    n, t = 0, 0.0
    while not sim.over:
        t0 = CLOCK()
        sim.step()
        t += CLOCK() - t0
        n += 1
    return n, t


def env_steps(path, observation, steps):
    import gymnasium as gym

    import slipwatch.gym  # noqa: F401

    env = gym.make("slipwatch/SlipNav-v0", scenario=path, observation=observation, overrides={})
    env.reset(seed=0)
    a = np.full(2, 2.0 / env.unwrapped.max_wheel_speed, dtype=np.float32)  # 2 rad/s
    n, t = 0, 0.0
    while n < steps:
        t0 = CLOCK()
        _, _, term, trunc, _ = env.step(a)
        t += CLOCK() - t0
        n += 1
        if term or trunc:
            env.reset(seed=n)
    return n, t


def median_rate(f, repeat):
    rates = []
    for _ in range(repeat):
        n, t = f()
        rates.append(n / t)
    return statistics.median(rates)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=None, help="scenario file (default: the embedded default)")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--cli", default=None, help="the slipwatch binary (default: target/release/slipwatch)")
    ap.add_argument("--clock", choices=["wall", "cpu"], default="wall", help="what times the steps")
    o = ap.parse_args()
    global CLOCK
    CLOCK = time.thread_time if o.clock == "cpu" else time.perf_counter
    print(f"load average {os.getloadavg()[0]:.1f}, clock {o.clock}")
    p = o.scenario
    # Round-robin: each repeat measures every variant once, so a spell of load on the
    # shared host falls on all of them rather than on whichever ran then.
    variants = {
        "rust": lambda: rust_rate_steps(p, False),
        "rustf": lambda: rust_rate_steps(p, True),
        "py": lambda: sim_steps(p, False),
        "pyf": lambda: sim_steps(p, True),
        "state": lambda: env_steps(p, "state", 600),
        "frame": lambda: env_steps(p, "frame", 600),
    }
    rates = {k: [] for k in variants}
    for _ in range(o.repeat):
        for k, f in variants.items():
            n, t = f()
            rates[k].append(n / t)
    r = {k: statistics.median(v) for k, v in rates.items()}
    rows = [
        ("rust Session::step", r["rust"], 0.0),
        ("rust, frames kept", r["rustf"], 0.0),
        ("Sim.step (camera pose)", r["py"], r["rust"] / r["py"] - 1),
        ("Sim.step + frame", r["pyf"], r["rustf"] / r["pyf"] - 1),
        ("SlipNav-v0 state", r["state"], r["rust"] / r["state"] - 1),
        ("SlipNav-v0 frame", r["frame"], r["rustf"] / r["frame"] - 1),
    ]
    print(f"{'what':<26}{'steps/s':>10}{'vs rust':>10}")
    for name, rate, extra in rows:
        print(f"{name:<26}{rate:>10.0f}{extra * 100:>9.1f}%")

    root = Path(__file__).resolve().parents[2]
    cli = o.cli or os.path.join(os.environ.get("CARGO_TARGET_DIR", root / "target"), "release", "slipwatch")
    if Path(cli).exists():
        def cli_run():
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                args = [cli, "run", *([p] if p else []), "-o", os.path.join(d, "r"), "--frames", "none"]
                subprocess.run(args, check=True, capture_output=True)
                return 1, time.perf_counter() - t0

        def py_run():
            t0 = time.perf_counter()
            slipwatch.run(p)
            return 1, time.perf_counter() - t0

        c = 1 / median_rate(cli_run, o.repeat)
        r = 1 / median_rate(py_run, o.repeat)
        print(f"run(): {r:.3f} s; CLI run --frames none: {c:.3f} s ({(r / c - 1) * 100:+.1f} %)")
    else:
        print(f"no CLI at {cli}: run() not compared", file=sys.stderr)


if __name__ == "__main__":
    main()
