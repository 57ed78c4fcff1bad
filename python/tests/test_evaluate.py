"""Python detectors over a sweep's draws, scored like the built-ins."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest

import pydetectors
import slipwatch
from conftest import ROOT

SLIP = ROOT / "tests" / "scenarios" / "slip_left.toml"
RUNS = 6


@pytest.fixture(scope="module")
def builtin():
    return slipwatch.sweep(SLIP, runs=RUNS).runs


@pytest.fixture(scope="module")
def python_cusum():
    return slipwatch.evaluate(SLIP, pydetectors.Cusum, RUNS)


def test_a_python_cusum_gives_the_builtin_sweeps_rows(builtin, python_cusum):
    assert (builtin["status"] == "ok").all()
    # Every column: the detections, latencies and diagnoses, and the score maxima bit for bit.
    pd.testing.assert_frame_equal(python_cusum, builtin)
    assert builtin["detection"].notna().any(), "the sweep has detections to compare"


def test_a_detector_that_never_alarms_detects_nothing(builtin):
    never = slipwatch.evaluate(SLIP, pydetectors.Never, [0, 2], executor=ThreadPoolExecutor(1))
    assert list(never.columns) == list(builtin.columns)
    assert list(never["index"]) == [0, 2]
    assert never["detection"].isna().all()
    assert list(never["seed"]) == list(builtin["seed"].iloc[[0, 2]])
    assert list(never["fault"]) == list(builtin["fault"].iloc[[0, 2]])


def test_a_detector_that_raises_raises_its_own_exception():
    with pytest.raises(ZeroDivisionError, match="broken on purpose"):
        slipwatch.evaluate(SLIP, pydetectors.Broken, 1, executor=ThreadPoolExecutor(1))


def test_a_dask_local_cluster_gives_the_same_dataframe(python_cusum):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = slipwatch.evaluate(SLIP, pydetectors.Cusum, RUNS, executor=client.get_executor())
    pd.testing.assert_frame_equal(remote, python_cusum)


GRID = ROOT / "python" / "tests" / "scenarios" / "slip_grid.toml"


def test_evaluate_honours_the_sweep_grid(cli, tmp_path):
    """Two grid keys (the threshold the Python CUSUM reads from `hello`, and the filter's
    particles), 4 points × 2 runs: the rows of `slipwatch sweep --runs 2`, grid columns too."""
    out = tmp_path / "grid-sweep"
    cli("sweep", GRID, "--runs", 2, "-o", out, "--jobs", 1)
    want = pd.read_csv(out / "runs.csv")
    assert len(want) == 8 and {"detector.threshold", "filter.particles"} <= set(want.columns)
    got = slipwatch.evaluate(GRID, pydetectors.Cusum, 2)
    pd.testing.assert_frame_equal(got, want)
    assert sorted(set(want["detector.threshold"])) == [20.0, 45.0]
    # Each point runs its own scenario: the filter's particles change its error.
    by = want.set_index(["detector.threshold", "filter.particles", "seed"])["mean_error"]
    assert (by.xs(200, level=1) != by.xs(400, level=1)).all()
    # Row indices of the same sweep pick the same rows; with a grid they need per_point.
    some = slipwatch.evaluate(GRID, pydetectors.Cusum, [7, 2], per_point=2, executor=ThreadPoolExecutor(1))
    pd.testing.assert_frame_equal(some, want.iloc[[7, 2]].reset_index(drop=True))
    with pytest.raises(ValueError, match="per_point"):
        slipwatch.evaluate(GRID, pydetectors.Cusum, [0])
    with pytest.raises(ValueError, match="outside"):
        slipwatch.evaluate(GRID, pydetectors.Cusum, [8], per_point=2)


class Collect(pydetectors.FrameProbe):
    def __init__(self, store):
        self.store = store

    def step(self, msg):
        self.store.append((msg["step"], msg.get("frame")))
        return super().step(msg)


def test_a_detector_that_asks_for_frames_gets_the_camera_frames():
    frames = []
    never = slipwatch.evaluate(SLIP, lambda: Collect(frames), [1], executor=ThreadPoolExecutor(1))
    assert never["status"].tolist() == ["ok"]
    assert len(frames) > 50 and [k for k, _ in frames] == list(range(1, len(frames) + 1))
    # The same frames, bit for bit, that the step API hands out for sweep run 1, up to the
    # step where its built-in detector's alarm changes the run.
    sim = slipwatch.Sim(SLIP, frames=True, index=1)
    sim.reset()
    same = 0
    for k, f in frames:
        obs, _ = sim.step()
        assert obs["step"] == k
        if f is None or obs["frame"] is None:
            assert f is None and obs["frame"] is None
        else:
            assert np.array_equal(f, obs["frame"])
            same += 1
        if obs["detector"]["alarm"] or sim.over:
            break
    assert same > 20
    # A detector may keep its arrays: they are its own, not a view of a reused buffer.
    assert not np.array_equal(frames[0][1], frames[40][1])
    # The external protocol's raw frame gives the same scores as the array.
    a = slipwatch.evaluate(SLIP, pydetectors.FrameProbe, [1], executor=ThreadPoolExecutor(1))
    r = slipwatch.evaluate(SLIP, pydetectors.RawFrameProbe, [1], executor=ThreadPoolExecutor(1))
    assert a["max_score_nominal"].iloc[0] > 0
    pd.testing.assert_frame_equal(a, r)
    with pytest.raises(ValueError, match='frames must be "none", "array", "png" or "raw"'):
        slipwatch.evaluate(SLIP, pydetectors.BadFrames, [0], executor=ThreadPoolExecutor(1))
