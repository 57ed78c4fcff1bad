"""Shared fixtures: the repository root and the CLI binary the bindings are compared with."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Run the `slipwatch` CLI: $SLIPWATCH_BIN, else the release binary under the target
    folder ($CARGO_TARGET_DIR or target/), built when missing."""
    exe = os.environ.get("SLIPWATCH_BIN")
    if not exe:
        target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
        exe = str(target / "release" / "slipwatch")
        if not Path(exe).exists():
            if not shutil.which("cargo"):
                pytest.fail(f"no slipwatch binary at {exe} and no cargo to build it")
            subprocess.run(["cargo", "build", "--release", "--bin", "slipwatch"], cwd=ROOT, check=True)

    def raw(*args):
        return subprocess.run([exe, *map(str, args)], cwd=ROOT, capture_output=True, text=True)

    def call(*args):
        p = raw(*args)
        assert p.returncode == 0, f"slipwatch {' '.join(map(str, args))}: {p.stderr}"
        return p

    call.raw = raw
    return call
