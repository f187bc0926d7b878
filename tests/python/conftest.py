"""Shared fixtures of the Python tests: where the built programs are, and one run
of the paper's experiment that several tests read."""

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def target_dir() -> Path:
    """Cargo's target directory (CARGO_TARGET_DIR if set)."""
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


@pytest.fixture(scope="session")
def pendubot_bin() -> Path:
    """The release `pendubot` program (scripts/test.sh builds it)."""
    path = Path(os.environ.get("PENDUBOT_BIN", target_dir() / "release" / "pendubot"))
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with `cargo build --release -p pendubot-cli`")
    return path


@pytest.fixture(scope="session")
def paper_run(pendubot_bin, tmp_path_factory):
    """`pendubot run` of the whole experiment: (output directory, metrics from stdout)."""
    out = tmp_path_factory.mktemp("paper")
    done = subprocess.run(
        [str(pendubot_bin), "run", "--out", str(out), "--json"],
        check=True,
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    return out, json.loads(done.stdout)
