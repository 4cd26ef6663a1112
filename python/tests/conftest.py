"""Shared fixtures of the Python package's tests (docs/python.md, "Tests")."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# a dam break small enough for a test: 8 particles across the column (~200 particles), to
# t = 1.5 √(a/2g); its walls give wall_forces.csv, its snapshots every 0.5 the particles/ series
DAM = dict(resolution=8, t_end=1.5, snapshot_every=0.5, threads=2)


def cli_sets(keys):
    out = []
    for k, v in keys.items():
        out += ["--set", f"{k}={v}"]
    return out


@pytest.fixture(scope="session")
def cli() -> Path:
    """The command line built from this tree: $DELTASPH_CLI, or target/release/deltasph."""
    p = Path(os.environ.get("DELTASPH_CLI", ROOT / "target" / "release" / "deltasph"))
    if not p.is_file():
        pytest.fail(
            f"{p} not found: build the command line (cargo build --release) or set DELTASPH_CLI "
            "to its path; the tests compare the package's outputs with it"
        )
    return p


def run_cli(cli, case, out, keys):
    subprocess.run([str(cli), "run", case, "-q", "--out", str(out), *cli_sets(keys)], check=True)
