"""Protocol v2 of the service (docs/PROTOCOL.md §8) from outside Rust: sessions with
an owner, the applied torque, safe retry, and a Python rig in real time.

Every "nothing changed" is checked against a twin: a second session on the other
instance of the same server, driven with the same measurements, must give the same
bytes (all but the session id) at every honest step."""

import math
import struct

import pytest

from adrc_zenoh_client import (
    SEQ_UNKNOWN,
    STATUS,
    STEP_REPLY,
    STEP_REPLY_V2,
    STEP_REQUEST_V2,
    AdrcZenohClient,
    AdrcZenohClientV2,
    ServiceError,
    encode_reset_v2,
    encode_step,
    encode_step_v2,
)
from pendubot_plant import TS, RigStopped, disturbance, rk4, run_rig

BUSY, WRONG_SESSION, BAD_APPLIED_TORQUE = 10, 11, 12
OUT_OF_SEQUENCE, BAD_LENGTH, UNSUPPORTED_VERSION, MALFORMED_RESET = 4, 1, 2, 8
SESSION_MAX = 2**53 - 1
UPRIGHT = math.pi / 2.0


def reals(reply_bytes: bytes) -> bytes:
    """The bytes of a v2 reply after its session: seq, status and the five reals."""
    assert len(reply_bytes) == STEP_REPLY_V2.size
    return reply_bytes[8:]


def assert_refused(reply, status, session, seq):
    """A refusal: the status, the request's session and seq, and every real 0."""
    assert STATUS[status]
    assert (reply.session, reply.seq, reply.status) == (session, seq, status), (reply, STATUS.get(reply.status))
    assert (reply.tau1, reply.flat_output, reply.flat_reference, reply.tracking_error, reply.disturbance_estimate) == (0.0,) * 5
    for field in reply[3:]:
        assert math.copysign(1.0, field) == 1.0, reply  # +0.0, the bytes of §8.3


def v2(service, instance):
    return AdrcZenohClientV2(service.endpoint, instance)


class Twin:
    """A session under test and a reference session on another instance, in
    lockstep with one plant: every honest step goes to both and must agree."""

    def __init__(self, service):
        self.test = v2(service, "cli")
        self.ref = v2(service, "py")
        self.test.reset()
        self.ref.reset()
        self.x = [UPRIGHT, 0.0, 0.0, 0.0]
        self.k = 0
        self.applied = 0.0

    def request(self, client, **change):
        fields = dict(
            session=client.session_id, seq=self.k, t=self.k * TS, theta1=self.x[0], theta2=self.x[1], applied_tau1=self.applied
        )
        fields.update(change)
        return encode_step_v2(**fields)

    def honest(self, n=1):
        """n honest steps on both sessions; returns the test session's last reply bytes."""
        for _ in range(n):
            mine = self.test.step_bytes(self.request(self.test))
            theirs = self.ref.step_bytes(self.request(self.ref))
            reply = STEP_REPLY_V2.unpack(mine)
            assert reply[:3] == (self.test.session_id, self.k, 0), (self.k, reply, STATUS.get(reply[2]))
            assert reals(mine) == reals(theirs), f"step {self.k}: the session under test left its twin"
            tau = reply[3]
            self.x = rk4(self.x, tau, disturbance(self.k * TS))
            self.applied = tau
            self.k += 1
        return mine

    def close(self):
        self.test.close()
        self.ref.close()


# (1) -------------------------------------------------------------------------------


def test_v2_lockstep_gives_the_bits_of_v1(zenoh_service):
    """The whole 50 s experiment: v2 with every applied_tau1 = the previous reply's
    tau1 answers the bits v1 answers on another instance, step by step."""
    one = AdrcZenohClient(zenoh_service.endpoint, "py")
    two = v2(zenoh_service, "cli")
    one.reset()
    session, message = two.reset()
    assert 1 <= session <= SESSION_MAX, (session, message)
    x = [UPRIGHT, 0.0, 0.0, 0.0]
    applied = 0.0
    max_e_before = 0.0
    steps = 50000
    for k in range(steps):
        t = k * TS
        r1 = one.step(k, t, x[0], x[1])
        r2 = two.step(k, t, x[0], x[1], applied)
        assert (r2.session, r2.seq, r2.status) == (session, k, 0)
        assert STEP_REPLY_V2.pack(*r2)[16:] == STEP_REPLY.pack(*r1)[8:], f"step {k}: v2 {r2} != v1 {r1}"
        if t < 22.0:
            max_e_before = max(max_e_before, abs(r2.tracking_error))
        x = rk4(x, r2.tau1, disturbance(t))
        applied = r2.tau1
    assert max_e_before < 0.1  # the paper's experiment, tracking before the pushes
    one.close()
    two.close()


# (2) -------------------------------------------------------------------------------


def test_a_live_session_belongs_to_its_client(zenoh_service):
    owner = v2(zenoh_service, "cli")
    other = v2(zenoh_service, "cli")
    first, _ = owner.reset()
    assert 1 <= first <= SESSION_MAX
    owner.step(0, 0.0, UPRIGHT, 0.0, 0.0)

    # Without the id: busy, session 0, and the owner's session goes on.
    status, session, message = other.reset_raw(b"")
    assert (status, session) == (BUSY, 0), (status, session, message)
    with pytest.raises(ServiceError) as e:
        other.reset()
    assert e.value.status == BUSY
    with pytest.raises(ServiceError) as e:
        other.reset({"controller": {"sample_time": 0.001}})
    assert e.value.status == BUSY
    assert other.session_id is None
    owner.step(1, 0.001, UPRIGHT, 0.0, 0.0)

    # Another id: wrong_session; the owner's session goes on.
    wrong = first + 1 if first < SESSION_MAX else first - 1
    status, session, _ = other.reset_raw(encode_reset_v2(session=wrong))
    assert (status, session) == (WRONG_SESSION, 0)
    status, _, _ = other.reset_raw(encode_reset_v2(session=wrong, takeover=False))
    assert status == WRONG_SESSION
    owner.step(2, 0.002, UPRIGHT, 0.0, 0.0)

    # With the live session's id: a new session at sample 0; the old id is dead.
    second, _ = other.reset(session=first)
    assert 1 <= second <= SESSION_MAX and second != first
    assert_refused(owner.step_raw(encode_step_v2(first, 3, 0.003, UPRIGHT, 0.0, 0.0)), WRONG_SESSION, first, 3)
    assert other.step(0, 0.0, UPRIGHT, 0.0, 0.0).status == 0

    # The owner restarts its own session with the id it holds (now `second`).
    third, _ = owner.reset(session=second)
    assert third not in (first, second)
    assert owner.step(0, 0.0, UPRIGHT, 0.0, 0.0).status == 0
    assert_refused(other.step_raw(other.encode_step(1, 0.001, UPRIGHT, 0.0, 0.0)), WRONG_SESSION, second, 1)

    # takeover replaces whatever session is live, without its id.
    fourth, _ = other.reset(takeover=True)
    assert fourth not in (first, second, third)
    assert other.step(0, 0.0, UPRIGHT, 0.0, 0.0).status == 0
    assert_refused(owner.step_raw(owner.encode_step(1, 0.001, UPRIGHT, 0.0, 0.0)), WRONG_SESSION, third, 1)
    owner.close()
    other.close()


def test_a_v1_step_on_a_v2_session_is_busy(zenoh_service):
    """§8.6: a step of the other protocol than the one that started the live session."""
    two = v2(zenoh_service, "cli")
    one = AdrcZenohClient(zenoh_service.endpoint, "cli")
    two.reset()
    two.step(0, 0.0, UPRIGHT, 0.0, 0.0)
    reply = one.step_raw(encode_step(1, 0.001, UPRIGHT, 0.0))
    assert (reply.seq, reply.status, reply.tau1) == (1, BUSY, 0.0), reply
    # ... and it changed nothing.
    assert two.step(1, 0.001, UPRIGHT, 0.0, 0.0).status == 0
    one.close()
    two.close()


def test_v2_reset_payloads(zenoh_service):
    """§8.4: `version` absent or 2 on v2 (unsupported_version for 1), `session` and
    `takeover` refused by v1 like any unknown key; refusals carry session 0."""
    two = v2(zenoh_service, "cli")
    one = AdrcZenohClient(zenoh_service.endpoint, "py")
    status, session, _ = two.reset_raw(b'{"version": 1}')
    assert (status, session) == (UNSUPPORTED_VERSION, 0)
    status, session, _ = two.reset_raw(b'{"version": 3}')
    assert (status, session) == (UNSUPPORTED_VERSION, 0)
    status, session, _ = two.reset_raw(b"\xff\xfe")
    assert (status, session) == (MALFORMED_RESET, 0)
    status, session, _ = two.reset_raw(b'{"takeover": 1}')
    assert (status, session) == (MALFORMED_RESET, 0)
    status, session, _ = two.reset_raw(b'{"sessions": 1}')
    assert (status, session) == (MALFORMED_RESET, 0)
    session, _ = two.reset({"version": 2})
    assert 1 <= session <= SESSION_MAX
    assert one.reset_raw(b'{"version": 2}')[0] == UNSUPPORTED_VERSION
    assert one.reset_raw(b'{"takeover": true}')[0] == MALFORMED_RESET
    assert one.reset_raw(b'{"session": 1}')[0] == MALFORMED_RESET
    one.close()
    two.close()


# (3) -------------------------------------------------------------------------------


def test_a_step_with_a_wrong_session_changes_nothing(zenoh_service):
    twin = Twin(zenoh_service)
    twin.honest(10)
    mine = twin.test.session_id
    for wrong in (0, mine + 1 if mine < SESSION_MAX else mine - 1, twin.ref.session_id, SEQ_UNKNOWN):
        reply = twin.test.step_raw(twin.request(twin.test, session=wrong))
        assert_refused(reply, WRONG_SESSION, wrong, twin.k)
    twin.honest(10)
    twin.close()


# (4) -------------------------------------------------------------------------------


def test_a_non_finite_applied_torque_changes_nothing(zenoh_service):
    twin = Twin(zenoh_service)
    twin.honest(10)
    for bad in (math.nan, math.inf, -math.inf, struct.unpack("<d", b"\x01\x00\x00\x00\x00\x00\xf8\xff")[0]):
        reply = twin.test.step_raw(twin.request(twin.test, applied_tau1=bad))
        assert_refused(reply, BAD_APPLIED_TORQUE, twin.test.session_id, twin.k)
    twin.honest(10)
    twin.close()


def test_the_server_advances_with_the_applied_torque(zenoh_service):
    """§8.7.2: step k's reply follows the torque the rig says it applied, not
    τ_{k-1}; the twin told the truth, the session under test another torque."""
    twin = Twin(zenoh_service)
    twin.honest(10)
    mine = twin.test.step_bytes(twin.request(twin.test, applied_tau1=twin.applied + 0.5))
    theirs = twin.ref.step_bytes(twin.request(twin.ref))
    assert STEP_REPLY_V2.unpack(mine)[1:3] == (twin.k, 0)
    assert STEP_REPLY_V2.unpack(theirs)[1:3] == (twin.k, 0)
    assert reals(mine) != reals(theirs), "the applied torque did not reach the controller"
    twin.close()


# (5) -------------------------------------------------------------------------------


def test_safe_retry(zenoh_service):
    twin = Twin(zenoh_service)
    twin.honest(10)
    k = twin.k
    request = twin.request(twin.test)
    first = twin.test.step_bytes(request)
    assert STEP_REPLY_V2.unpack(first)[:3] == (twin.test.session_id, k, 0)
    # The identical request again: the identical reply, nothing advanced.
    for _ in range(3):
        assert twin.test.step_bytes(request) == first
    # The same seq with anything else: out_of_sequence.
    for change in (
        dict(theta1=twin.x[0] + 1e-3),
        dict(theta2=twin.x[1] + 1e-3),
        dict(applied_tau1=twin.applied + 1e-3),
        dict(t=k * TS + 1e-12),
    ):
        reply = twin.test.step_raw(twin.request(twin.test, **change))
        assert_refused(reply, OUT_OF_SEQUENCE, twin.test.session_id, k)
    # An older seq and a gap: out_of_sequence too.
    for seq in (k - 1, 0, k + 2):
        reply = twin.test.step_raw(twin.request(twin.test, seq=seq, t=seq * TS))
        assert_refused(reply, OUT_OF_SEQUENCE, twin.test.session_id, seq)
    # The twin now sends step k once; both go on as if each had sent it once.
    theirs = twin.ref.step_bytes(twin.request(twin.ref))
    assert reals(first) == reals(theirs)
    tau = STEP_REPLY_V2.unpack(first)[3]
    twin.x = rk4(twin.x, tau, disturbance(k * TS))
    twin.applied = tau
    twin.k += 1
    twin.honest(10)
    twin.close()


# (6) -------------------------------------------------------------------------------


def test_a_request_is_48_bytes(zenoh_service):
    assert STEP_REQUEST_V2.size == 48 and STEP_REPLY_V2.size == 64
    bad_length = STEP_REPLY_V2.pack(0, SEQ_UNKNOWN, BAD_LENGTH, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert len(bad_length) == 64
    client = v2(zenoh_service, "cli")
    # No session yet, then with a live one (its id in the bytes): always the same reply.
    assert client.step_bytes(bytes(47)) == bad_length
    twin = Twin(zenoh_service)
    twin.honest(5)
    full = twin.request(twin.test)
    assert len(full) == 48
    for payload in [full[:47], full + b"\x00", b"", full[:32], full + bytes(8), bytes(range(200))]:
        assert twin.test.step_bytes(payload) == bad_length, len(payload)
    twin.honest(5)
    twin.close()
    client.close()


# (7) -------------------------------------------------------------------------------

RIG_KEYS = {"steps", "deadline_misses", "max_consecutive_misses", "fallback_steps", "rtt_p50_us", "rtt_p99_us", "rtt_max_us", "rows"}


def test_rig_stops_after_consecutive_misses(zenoh_service):
    client = v2(zenoh_service, "cli")
    with pytest.raises(RigStopped) as e:
        run_rig(client, duration=3.0, deadline_fraction=0.001, max_consecutive_misses=20)
    r = e.value.result
    assert RIG_KEYS <= set(r)
    assert e.value.status is None and "20 deadline misses in a row" in str(e.value)
    assert r["steps"] == len(r["rows"]) == 20
    assert r["deadline_misses"] == r["max_consecutive_misses"] == r["fallback_steps"] == 20
    assert r["rtt_p50_us"] is None and r["rtt_max_us"] is None
    assert [row[4] for row in r["rows"]] == [False] * 20
    assert r["rows"][-1][3] == 0.0  # stopped with zero torque
    client.close()


def test_rig_runs_in_real_time(zenoh_service):
    client = v2(zenoh_service, "cli")
    # A session of the client's own first: run_rig restarts it with its id.
    client.reset()
    # Misses are allowed (a VM is not a real-time host); only a stall of half a
    # second in a row stops the run.
    r = run_rig(client, duration=3.0, deadline_fraction=0.8, on_miss="hold", max_consecutive_misses=500)
    client.close()
    assert RIG_KEYS <= set(r)
    steps = r["steps"]
    assert steps == len(r["rows"]) == 3000
    assert 0 <= r["max_consecutive_misses"] <= r["deadline_misses"] <= r["fallback_steps"] <= steps
    rows = r["rows"]
    assert sum(not row[4] for row in rows) == r["fallback_steps"]
    assert all(row[0] == k * TS for k, row in enumerate(rows))
    assert all(math.isfinite(v) for row in rows for v in row[:4])
    # "hold": a fallback sample applied the torque of the sample before it.
    for k, row in enumerate(rows):
        if not row[4]:
            assert row[3] == (rows[k - 1][3] if k else 0.0)
    if r["deadline_misses"] < steps:
        assert 0 < r["rtt_p50_us"] <= r["rtt_p99_us"] <= r["rtt_max_us"]
        assert r["rtt_p50_us"] < 0.8 * TS * 1e6  # in time, by definition
    # Until its first fallback the rig drove the plant exactly as lockstep does.
    first_miss = next((k for k, row in enumerate(rows) if not row[4]), steps)
    one = AdrcZenohClient(zenoh_service.endpoint, "py")
    one.reset()
    x = [UPRIGHT, 0.0, 0.0, 0.0]
    for k in range(first_miss):
        t = k * TS
        reply = one.step(k, t, x[0], x[1])
        assert rows[k] == (t, x[0], x[1], reply.tau1, True), k
        x = rk4(x, reply.tau1, disturbance(t))
    one.close()
    if r["deadline_misses"] == 0:
        assert max(abs(row[1] - UPRIGHT) for row in rows) < 0.5
