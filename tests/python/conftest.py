"""Shared fixtures of the Python tests: where the built programs are, and one run
of the paper's experiment that several tests read; for the service tests, the
release binaries built by scripts/test.sh, servers on free loopback ports and unique
iceoryx2 prefixes."""

import glob
import json
import os
import socket
import subprocess
import sys
import uuid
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


# --- the service (issue 4) ---------------------------------------------------

sys.path.insert(0, str(Path(__file__).resolve().parent))


def bin_dir() -> Path:
    if os.environ.get("ADRC_BIN_DIR"):
        return Path(os.environ["ADRC_BIN_DIR"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release"


def binary(name: str) -> str:
    path = bin_dir() / name
    if not path.exists():
        pytest.fail(f"{path} is missing: scripts/test.sh builds it (cargo build --release -p service-programs -p pendubot-cli)")
    return str(path)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Service:
    """A pendubot-adrc-service process."""

    def __init__(self, args):
        self.proc = subprocess.Popen(
            [binary("pendubot-adrc-service"), *args],
            stdout=subprocess.PIPE,
            text=True,
        )
        line = self.proc.stdout.readline()
        if "serving" not in line:
            self.proc.kill()
            raise RuntimeError(f"the service did not start: {line!r}")

    def stop(self):
        self.proc.terminate()
        rc = self.proc.wait(timeout=20)
        assert rc == 0, f"the service exited with {rc}"


@pytest.fixture
def zenoh_service():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    svc = Service(["--transport", "zenoh", "--listen", endpoint, "--instance", "py", "--instance", "cli"])
    svc.endpoint = endpoint
    yield svc
    if svc.proc.poll() is None:
        svc.stop()


@pytest.fixture
def iceoryx2_service():
    prefix = f"adrcpy{uuid.uuid4().hex[:10]}_"
    svc = Service(["--transport", "iceoryx2", "--iceoryx2-prefix", prefix, "--instance", "cli"])
    svc.prefix = prefix
    yield svc
    if svc.proc.poll() is None:
        svc.stop()
    # iceoryx2 keeps one domain-wide node counter per prefix by design; with no
    # process left on this prefix, remove it, then nothing may remain.
    for f in glob.glob(f"/dev/shm/{prefix}*global_mgmt"):
        os.remove(f)
    left = glob.glob(f"/dev/shm/{prefix}*") + glob.glob(f"/tmp/iceoryx2/**/{prefix}*", recursive=True)
    assert not left, f"iceoryx2 files left behind: {left}"


# --- the importer runs (test_importers.py, test_ssp.py) ---------------------------

@pytest.fixture(scope="session")
def lockstep(tmp_path_factory):
    """examples/cosim_fmpy.py's run (FMPy, Gauss-Seidel): its trace.csv, which is
    `pendubot run`'s to the bit (test_fmu_plant.py)."""
    from fmu_support import EXAMPLE, built_fmu, run

    out = tmp_path_factory.mktemp("cosim_fmpy")
    run([sys.executable, EXAMPLE, "--controller", built_fmu("PendubotADRC"),
         "--plant", built_fmu("PendubotPlant"), "--out", out], out)
    return out / "trace.csv"


@pytest.fixture(scope="session")
def runs(tmp_path_factory):
    """The runs of importer_runs.py, each once: (master, *arguments) -> the arrays
    of its .npz by name (`rows`, `end_time`, ...)."""
    from fmu_support import master_run

    cache = {}

    def get(master, *args):
        key = (master, *map(str, args))
        if key not in cache:
            cache[key] = master_run(master, tmp_path_factory.mktemp(master), *args)
        return cache[key]

    return get
