"""The model-free vs CUSUM example runs end to end (few runs)."""

import subprocess
import sys

from conftest import ROOT


def test_the_example_fits_and_compares(tmp_path):
    plot = tmp_path / "latency.png"
    script = ROOT / "python" / "examples" / "model_free_vs_cusum.py"
    args = [sys.executable, script, "--runs", "3", "--train", "4"]
    try:
        import matplotlib  # noqa: F401

        args += ["--plot", plot]
    except ImportError:
        plot = None
    p = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "fitted on 4 runs" in p.stdout
    assert "model-free" in p.stdout and "cusum (built-in)" in p.stdout
    if plot is not None:
        assert plot.stat().st_size > 0
