"""The win64 DLLs of both packaged FMUs, run for real under Wine by Windows builds of
two importers (scripts/test.sh builds them with scripts/cargo-win64):

- `replay.exe` (fmu-import's example `replay`): the controller FMU fed the measured
  angles of the paper's experiment; its torques are compared to the bit with the
  same program's on linux64, and FMU states cross from one platform to the other;
- `fmi-crate-importer.exe` (tests/fmi-crate, the `fmi` crate of crates.io): the
  closed loop of the two FMUs, 50 s, whose trace.csv is compared with linux64's.

The model-independent conformance suite and the hostile-input reproductions run on
the same DLLs under Wine as the FMUs' own Rust tests (scripts/test.sh,
`PENDUBOT_UNPACKED_FMUS`)."""

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

from fmu_support import built_fmu, target_dir

WIN64_TARGET = "x86_64-win7-windows-gnu"
SAVE_AT = 25_000  # the sample an FMU state crosses platforms at (mid-experiment, between the pushes)


def wine() -> str:
    path = shutil.which("wine64") or "/usr/lib/wine/wine64"
    if not Path(path).exists():
        pytest.fail("wine64 is missing: `bash scripts/setup.sh` installs it (Debian's wine64)")
    return path


def wine_env() -> dict:
    """The environment of scripts/cargo-win64's runner: its prefix, no debug chatter."""
    env = dict(os.environ)
    env.setdefault("WINEPREFIX", str(target_dir() / "win64" / "wineprefix"))
    env.setdefault("WINEDEBUG", "-all")
    return env


def program(platform: str, name: str) -> list[str]:
    """The command that starts `name` (a path under release/) built for `platform`."""
    if platform == "linux64":
        path = target_dir() / "release" / name
        command = [str(path)]
    else:
        path = target_dir() / "win64" / WIN64_TARGET / "release" / f"{name}.exe"
        command = [wine(), str(path)]
    if not path.exists():
        pytest.fail(f"{path} is missing: scripts/test.sh builds it")
    return command


def run(platform: str, name: str, *args, check=True) -> subprocess.CompletedProcess:
    """Runs `name` built for `platform` with `args`; with `check`, it must succeed."""
    command = [*program(platform, name), *map(str, args)]
    done = subprocess.run(command, capture_output=True, text=True, stdin=subprocess.DEVNULL,
                          env=wine_env(), timeout=600)
    if check:
        assert done.returncode == 0, f"{command} exited with {done.returncode}:\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def measurements(paper_run) -> Path:
    """The measured angles: trace.csv of `pendubot run` (the paper's experiment)."""
    out, _ = paper_run
    return out / "trace.csv"


@pytest.fixture(scope="module")
def replays(measurements, tmp_path_factory) -> dict:
    """The controller's torques for the measurements, on each platform."""
    out = tmp_path_factory.mktemp("replay")
    fmu = built_fmu("PendubotADRC")
    torques = {}
    for platform in ["linux64", "win64"]:
        torques[platform] = out / f"{platform}.txt"
        run(platform, "examples/replay", "--fmu", fmu, "--measurements", measurements,
            "--out", torques[platform])
    return torques


def test_the_win64_torques_of_the_measurements_are_linux64s_to_the_bit(replays):
    linux, win = (replays[p].read_text().splitlines() for p in ["linux64", "win64"])
    assert len(linux) == 50_000
    differ = [(a, b) for a, b in zip(linux, win) if a != b]
    assert len(win) == len(linux) and not differ, f"{len(differ)} samples differ, first {differ[:3]}"


@pytest.mark.parametrize("saved_on, resumed_on", [("linux64", "win64"), ("win64", "linux64")])
def test_an_fmu_state_serialized_on_one_platform_continues_to_the_bit_on_the_other(
        saved_on, resumed_on, measurements, replays, tmp_path):
    fmu = built_fmu("PendubotADRC")
    state = tmp_path / "state.bin"
    run(saved_on, "examples/replay", "--fmu", fmu, "--measurements", measurements,
        "--out", tmp_path / "saving.txt", "--save-state-at", SAVE_AT, "--state", state)
    assert state.stat().st_size > 100
    run(resumed_on, "examples/replay", "--fmu", fmu, "--measurements", measurements,
        "--out", tmp_path / "resumed.txt", "--resume-at", SAVE_AT, "--state", state)
    resumed = (tmp_path / "resumed.txt").read_text().splitlines()
    uninterrupted = replays[resumed_on].read_text().splitlines()[SAVE_AT:]
    assert resumed[0].startswith(f"{SAVE_AT} ")
    assert resumed == uninterrupted


def test_a_corrupt_state_is_refused_under_wine_with_the_reason(measurements, tmp_path):
    fmu = built_fmu("PendubotADRC")
    state = tmp_path / "state.bin"
    run("linux64", "examples/replay", "--fmu", fmu, "--measurements", measurements,
        "--out", tmp_path / "saving.txt", "--save-state-at", 10, "--state", state)
    blob = bytearray(state.read_bytes())
    blob[-20] ^= 0xFF
    state.write_bytes(bytes(blob))
    done = run("win64", "examples/replay", "--fmu", fmu, "--measurements", measurements,
               "--out", tmp_path / "resumed.txt", "--resume-at", 10, "--state", state, check=False)
    assert done.returncode == 1
    assert "fmi2DeSerializeFMUstate" in done.stderr and "checksum" in done.stderr, done.stderr


@pytest.fixture(scope="module")
def closed_loops(tmp_path_factory) -> dict:
    """trace.csv of the two FMUs in lockstep through the `fmi` crate, on each platform."""
    out = tmp_path_factory.mktemp("closed-loop")
    traces = {}
    for platform in ["linux64", "win64"]:
        run(platform, "fmi-crate-importer", "--controller", built_fmu("PendubotADRC"),
            "--plant", built_fmu("PendubotPlant"), "--out", out / platform)
        traces[platform] = out / platform / "trace.csv"
    return traces


# The bound on the closed loop's difference between the platforms, where their C
# libraries' sin and cos differ (README, "The FMUs on Windows"): a claim about the
# platforms, far above what was measured (1.2e-14 rad, 1.6e-14 rad, 1.0e-12 N·m under
# Wine 8.0) and far below what the experiment resolves.
ANGLE_BOUND = 1e-12  # rad
TORQUE_BOUND = 1e-9  # N·m


def read_trace(path: Path):
    import numpy as np
    return np.genfromtxt(path, delimiter=",", names=True)


def test_the_win64_closed_loop_is_linux64s_but_for_the_c_librarys_sin_and_cos(closed_loops, tmp_path):
    """trace.csv of the closed loop, both FMUs on win64 and on linux64: equal to the
    bit, or its first difference follows a row whose angles msvcrt.dll's sin or cos
    (Rust's f64::sin_cos and f64::cos on win64) takes to other bits than glibc's, no
    row differs before that, and the difference stays within the bounds above."""
    linux, win = (closed_loops[p].read_bytes() for p in ["linux64", "win64"])
    assert linux.count(b"\n") == 50_001 and win.count(b"\n") == 50_001
    if win == linux:
        return
    rows = {p: closed_loops[p].read_text().splitlines()[1:] for p in closed_loops}
    first = next(k for k, (a, b) in enumerate(zip(rows["linux64"], rows["win64"])) if a != b)
    # The trigonometry of the plant's model (1) at linux64's angles, on each platform.
    trig = {}
    for platform in ["linux64", "win64"]:
        done = run(platform, "examples/trig_bits", closed_loops["linux64"])
        trig[platform] = done.stdout.splitlines()
    assert len(trig["linux64"]) == len(trig["win64"]) == 50_000
    trig_first = next((k for k, (a, b) in enumerate(zip(trig["linux64"], trig["win64"])) if a != b), None)
    assert trig_first is not None, (
        f"the traces differ from row {first} on, but sin and cos agree on every row's angles")
    # Row k is the state at t_k; the step to it took the angles of row k - 1 (and RK4's
    # stages between): sin or cos differed at or before the step that first differs.
    assert trig_first <= first - 1, (trig_first, first)
    a, b = read_trace(closed_loops["linux64"]), read_trace(closed_loops["win64"])
    for name in ["t", "flat_reference", "applied"]:
        assert (a[name] == b[name]).all(), name
    for name in ["theta1", "theta2", "flat_output", "tracking_error"]:
        assert abs(a[name] - b[name]).max() < ANGLE_BOUND, name
    assert abs(a["tau1"] - b["tau1"]).max() < TORQUE_BOUND


def test_every_fmu_carries_linux64_and_win64_binaries():
    for name in ["PendubotADRC", "PendubotPlant", "PendubotPushes"]:
        with zipfile.ZipFile(built_fmu(name)) as z:
            binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
        assert binaries == [f"binaries/linux64/{name}.so", f"binaries/win64/{name}.dll"]
