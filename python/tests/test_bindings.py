"""The bindings against the CLI: the same scenario and seed give the same files."""

import json

import pandas as pd
import pytest

import slipwatch
from conftest import ROOT

SLIP = ROOT / "tests" / "scenarios" / "slip_left.toml"


def cli_run(cli, tmp_path, *args):
    out = tmp_path / "cli"
    cli("run", *args, "-o", out, "--frames", "none")
    summary = json.loads((out / "summary.json").read_text())
    return summary, (out / "trace.csv").read_text()


@pytest.mark.parametrize("scenario,seed", [(None, None), (SLIP, 11)])
def test_run_equals_the_cli_files(cli, tmp_path, scenario, seed):
    args = ([scenario] if scenario else []) + (["--seed", seed] if seed is not None else [])
    summary, trace = cli_run(cli, tmp_path, *args)
    r = slipwatch.run(scenario, seed=seed)
    assert r.summary == summary
    assert r.trace_csv == trace
    pd.testing.assert_frame_equal(r.trace, pd.read_csv(tmp_path / "cli" / "trace.csv"))
    assert r.events == summary["events"]
    assert r.summary["steps"] == len(r.trace) > 0


def test_an_episode_of_step_none_equals_the_cli_run(cli, tmp_path):
    summary, trace = cli_run(cli, tmp_path, SLIP, "--seed", 3)
    sim = slipwatch.Sim(SLIP, seed=3)
    obs, info = sim.reset()
    assert obs["step"] == 0
    n = 0
    while not sim.over:
        obs, info = sim.step(None)
        n += 1
        assert obs["step"] == n
    with pytest.raises(slipwatch.RunError):
        sim.step(None)
    r = sim.result()
    assert r.summary == summary
    assert r.trace_csv == trace
    with pytest.raises(slipwatch.RunError):
        sim.result()


def test_obs_holds_what_the_robot_has_and_info_the_truth():
    sim = slipwatch.Sim(SLIP, frames=True)
    sim.reset()
    obs, info = sim.step()
    assert set(obs) == {"step", "t", "encoders", "commands", "effort", "measurement", "filter", "detector", "frame"}
    assert "pose" not in obs and "fault_active" not in obs
    w, h = sim.camera_size
    assert obs["frame"].shape == (h, w, 3) and obs["frame"].dtype.name == "uint8"
    z = obs["measurement"]
    assert z is not None and len(z["pose"]) == 3 and len(z["cov"]) == 3
    # Perception reads the pose from the pixels: close to the truth, not equal to it.
    assert 0 < abs(z["pose"][0] - info["pose"][0]) + abs(z["pose"][1] - info["pose"][1]) < 0.1
    assert {"pose", "velocity", "fault_active", "on_slippery_floor", "contacts"} <= set(info)


def test_the_same_seed_gives_bit_identical_episodes():
    def episode(seed):
        sim = slipwatch.Sim(SLIP, seed=seed)
        sim.reset()
        rows = []
        for k in range(60):
            obs, info = sim.step([2.0, 2.5] if k % 2 else None)
            rows.append((obs["encoders"], obs["measurement"], obs["filter"]["estimate"], info["pose"]))
        return rows

    a, b = episode(5), episode(5)
    assert a == b
    assert episode(6) != a


def test_frames_or_not_the_episode_is_the_same():
    """Without frames only perception's window of each frame is rendered: every
    observation, the truth and the scored result are those of the whole-frame episode."""

    def episode(frames):
        sim = slipwatch.Sim(SLIP, seed=4, frames=frames)
        sim.reset()
        rows, kept = [], 0
        while not sim.over:
            obs, info = sim.step(None)
            kept += obs.pop("frame", None) is not None
            rows.append((obs, info))
        return rows, kept, sim.result()

    (a, none, ra), (b, kept, rb) = episode(False), episode(True)
    assert none == 0 and kept > 0.9 * len(b)
    assert len(a) == len(b) > 0
    assert repr(a) == repr(b)  # repr: floats exactly, NaN equal to NaN
    assert ra.summary == rb.summary and ra.trace_csv == rb.trace_csv


def test_commands_drive_the_wheels():
    sim = slipwatch.Sim()
    sim.reset()
    _, first = sim.step()
    for _ in range(30):
        obs, info = sim.step([0.0, 0.0])
        assert obs["commands"] == [0.0, 0.0]
    moved = abs(info["pose"][0] - first["pose"][0]) + abs(info["pose"][1] - first["pose"][1])
    assert moved < 0.05
    for _ in range(30):
        obs, info = sim.step([3.0, 3.0])
    assert obs["encoders"][0] > 2.0 and obs["encoders"][1] > 2.0


def test_a_fault_declared_from_python_is_acted_on_and_scored():
    sim = slipwatch.Sim()
    sim.reset()
    for _ in range(50):
        sim.step()
    sim.declare_fault({"kind": "slip", "wheel": "left", "confidence": 0.8})
    while not sim.over:
        sim.step()
    s = sim.result().summary
    assert s["detection"]["step"] == 51
    assert s["detection"]["diagnosis"]["kind"] == "slip"
    assert s["halted"]  # the default scenario's on_fault is halt
    with pytest.raises(ValueError):
        slipwatch.Sim().declare_fault({"kind": "slip", "confidence": 2.0})


def test_errors_carry_the_cli_message(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SLIP.read_text().replace("[task]", "[task]\nbogus = 1", 1).replace("map = \"", "map = \"../", 1))
    p = cli.raw("check", bad)
    assert p.returncode != 0
    lines = [l.removeprefix("error: ") for l in p.stderr.splitlines() if l.startswith("error: ")]
    assert len(lines) >= 1 and all(str(bad) in l for l in lines)
    for call in (slipwatch.run, slipwatch.check, slipwatch.Sim):
        with pytest.raises(slipwatch.ScenarioError) as e:
            call(bad)
        assert str(e.value).splitlines() == lines
    with pytest.raises(slipwatch.ScenarioError, match="overrides.filter.particles"):
        slipwatch.run(overrides={"filter.particles": -3})
    with pytest.raises(slipwatch.ScenarioError, match="cannot read"):
        slipwatch.Sim(tmp_path / "missing.toml")
    assert issubclass(slipwatch.ScenarioError, slipwatch.SlipwatchError)
    assert slipwatch.check(SLIP) == [] or all(isinstance(w, str) for w in slipwatch.check(SLIP))


def test_overrides_set_dotted_keys():
    base = slipwatch.run(SLIP)
    other = slipwatch.run(SLIP, overrides={"filter.particles": 300})
    assert base.summary["steps"] > 0 and other.summary["steps"] > 0
    assert not base.trace.equals(other.trace)


def test_sweep_equals_runs_csv(cli, tmp_path):
    out = tmp_path / "cli-sweep"
    cli("sweep", SLIP, "--runs", 4, "-o", out)
    s = slipwatch.sweep(SLIP, runs=4, jobs=2)
    pd.testing.assert_frame_equal(s.runs, pd.read_csv(out / "runs.csv"))
    assert s.summary == json.loads((out / "summary.json").read_text())
    kept = slipwatch.sweep(SLIP, runs=4, shard="2/2", out=tmp_path / "shard")
    assert (tmp_path / "shard" / "runs.csv").exists()
    assert list(kept.runs["index"]) == [1, 3]
