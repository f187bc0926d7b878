"""The service from outside Rust: the Python client of docs/PROTOCOL.md with a
Python plant, and `pendubot run --controller zenoh|iceoryx2` against the server."""

import json
import math
import struct
import subprocess

import pytest

from adrc_zenoh_client import STEP_REPLY, SEQ_UNKNOWN, AdrcZenohClient, ServiceError, encode_step
from conftest import binary
from pendubot_plant import run_experiment


def pendubot_run(*args, out):
    proc = subprocess.run(
        [binary("pendubot"), "run", "--no-plots", "--out", str(out), *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return proc


def test_python_plant_agrees_with_pendubot_run(zenoh_service, tmp_path):
    client = AdrcZenohClient(zenoh_service.endpoint, "py")
    ours = run_experiment(client)
    client.close()
    proc = pendubot_run(
        "--json", "--controller", "zenoh", "--instance", "cli", "--connect", zenoh_service.endpoint, out=tmp_path
    )
    theirs = json.loads(proc.stdout)
    assert "p50" in proc.stderr and "p99.9" in proc.stderr, proc.stderr
    assert ours["steps"] == theirs["steps"] == 50000
    for key in ["max_abs_tracking_error", "max_abs_tracking_error_before_disturbance", "rms_tracking_error", "max_abs_torque"]:
        assert math.isclose(ours[key], theirs[key], rel_tol=0, abs_tol=1e-6), (key, ours[key], theirs[key])
    for key in ["theta1_range", "theta2_range"]:
        for a, b in zip(ours[key], theirs[key]):
            assert abs(a - b) <= 1e-6, (key, ours[key], theirs[key])
    # The experiment is the paper's: stable, tracking well before the pushes.
    assert ours["max_abs_tracking_error_before_disturbance"] < 0.1


def test_trace_csv_is_identical_over_every_transport(zenoh_service, iceoryx2_service, tmp_path):
    pendubot_run("--controller", "inproc", out=tmp_path / "inproc")
    z = pendubot_run("--controller", "zenoh", "--instance", "cli", "--connect", zenoh_service.endpoint, out=tmp_path / "zenoh")
    i = pendubot_run(
        "--controller", "iceoryx2", "--instance", "cli", "--iceoryx2-prefix", iceoryx2_service.prefix, out=tmp_path / "iox"
    )
    reference = (tmp_path / "inproc" / "trace.csv").read_bytes()
    assert len(reference.splitlines()) == 50001
    assert (tmp_path / "zenoh" / "trace.csv").read_bytes() == reference
    assert (tmp_path / "iox" / "trace.csv").read_bytes() == reference
    for proc in (z, i):
        assert "round trip p50 / p99" in proc.stdout and "p99.9" in proc.stdout, proc.stdout


def test_the_replanning_variant_over_zenoh_is_in_process_to_the_bit(zenoh_service, tmp_path):
    """`[controller] variant = "replanning"` in the service's reset parameters: on a
    plant with 0.0152 N·m of joint-2 Coulomb friction, the lockstep run over zenoh
    writes the in-process trace, byte for byte, through the probe, the schedule's
    plan through stick and slip and the replans. The sample that makes the
    schedule's plan takes about 1.5 s, so the client waits longer than its default
    2 s for a reply."""
    config = tmp_path / "replanning.toml"
    config.write_text(
        "[plant.friction]\ncoulomb = [0.0, 0.0152]\ncoulomb_velocity = 0.01\n"
        '[controller]\nvariant = "replanning"\ntorque_limit = 5.5\n'
    )
    inproc = pendubot_run("--config", str(config), "--controller", "inproc", out=tmp_path / "inproc")
    assert "Coulomb (plan through stick and slip, replans)" in inproc.stdout, inproc.stdout
    pendubot_run(
        "--config",
        str(config),
        "--controller",
        "zenoh",
        "--instance",
        "cli",
        "--connect",
        zenoh_service.endpoint,
        "--service-timeout",
        "30",
        out=tmp_path / "zenoh",
    )
    reference = (tmp_path / "inproc" / "trace.csv").read_bytes()
    assert len(reference.splitlines()) == 50001
    assert (tmp_path / "zenoh" / "trace.csv").read_bytes() == reference


def test_realtime_reports_deadline_misses(iceoryx2_service, tmp_path):
    proc = pendubot_run(
        "--controller", "iceoryx2", "--instance", "cli", "--iceoryx2-prefix", iceoryx2_service.prefix,
        "--realtime", "--duration", "1", out=tmp_path,
    )
    assert "deadline misses" in proc.stdout, proc.stdout


def test_python_client_bad_input(zenoh_service):
    client = AdrcZenohClient(zenoh_service.endpoint, "py")
    with pytest.raises(ServiceError) as e:
        client.step(0, 0.0, 1.57, 0.0)
    assert e.value.status == 3  # no_session
    assert client.reset_raw(b'{"version": 2}')[0] == 2
    assert client.reset_raw(b"\xff\xfe")[0] == 8
    status, message = client.reset_raw(b'{"controller": {"eso": {"alpha1": 1.0}}}')
    assert status == 9 and "alpha1" in message
    client.reset()
    assert client.step(0, 0.0, 1.57, 0.0).status == 0
    for payload in [b"", b"\x01", encode_step(1, 0.001, 1.57, 0.0) + b"\x00", bytes(range(200))]:
        r = client.step_raw(payload)
        assert (r.seq, r.status, r.tau1) == (SEQ_UNKNOWN, 1, 0.0)
    assert client.step_raw(encode_step(1, 0.001, math.nan, 0.0)).status == 6
    assert client.step_raw(encode_step(2, 0.002, 1.57, 0.0)).status == 4
    assert client.step_raw(encode_step(0, 0.0, 1.57, 0.0)).status == 4
    assert client.step_raw(encode_step(1, 0.0015, 1.57, 0.0)).status == 5
    # The session goes on at seq 1 as if nothing happened.
    r = client.step(1, 0.001, 1.57, 0.0)
    assert STEP_REPLY.size == 56 and len(struct.pack("<Qddd", 0, 0, 0, 0)) == 32
    assert math.isfinite(r.tau1)
    client.close()
