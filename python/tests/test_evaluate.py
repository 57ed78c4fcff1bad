"""Python detectors over a sweep's draws, scored like the built-ins."""

from concurrent.futures import ThreadPoolExecutor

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
