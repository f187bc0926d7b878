"""A client of the Pendubot ADRC service over zenoh, protocol v1 (docs/PROTOCOL.md).

This is the example a rig builder copies: it needs only eclipse-zenoh and the
standard library's `struct`. Every byte on the wire is spelled out below.

    client = AdrcZenohClient("tcp/127.0.0.1:7447", "rig1")
    client.reset()                      # empty payload: the paper's controller
    for k in range(n):
        reply = client.step(k, k * 1e-3, theta1, theta2)
        apply_torque(reply.tau1)
    client.close()

Protocol v2 (docs/PROTOCOL.md §8: sessions with an owner, the applied torque,
safe retry) is AdrcZenohClientV2 below, beside v1 and independent of it.
"""

import json
import queue
import struct
import time
from typing import NamedTuple, Optional

import zenoh

PROTOCOL_VERSION = 1
PREFIX = "pendubot/adrc/v1"

# Step request, 32 bytes, little-endian: seq u64, t f64, theta1 f64, theta2 f64.
STEP_REQUEST = struct.Struct("<Qddd")
# Step reply, 56 bytes, little-endian: seq u64, status u64, tau1, flat_output,
# flat_reference, tracking_error, disturbance_estimate (all f64).
STEP_REPLY = struct.Struct("<QQddddd")
# Reset reply: status u64 little-endian, then a UTF-8 message.
RESET_REPLY_HEAD = struct.Struct("<Q")
# The seq of a reply to a request that could not be decoded.
SEQ_UNKNOWN = 0xFFFF_FFFF_FFFF_FFFF

STATUS = {
    0: "ok",
    1: "bad_length",
    2: "unsupported_version",
    3: "no_session",
    4: "out_of_sequence",
    5: "bad_time",
    6: "non_finite_input",
    7: "controller_fault",
    8: "malformed_reset",
    9: "invalid_parameters",
    10: "busy",
    11: "wrong_session",
    12: "bad_applied_torque",
}


class StepReply(NamedTuple):
    seq: int
    status: int
    tau1: float
    flat_output: float
    flat_reference: float
    tracking_error: float
    disturbance_estimate: float


class ServiceError(Exception):
    """The service refused a request, or did not answer."""

    def __init__(self, message: str, status: Optional[int] = None):
        super().__init__(message)
        self.status = status


def encode_step(seq: int, t: float, theta1: float, theta2: float) -> bytes:
    return STEP_REQUEST.pack(seq, t, theta1, theta2)


def decode_step_reply(data: bytes) -> StepReply:
    if len(data) != STEP_REPLY.size:
        raise ServiceError(f"step reply of {len(data)} bytes instead of {STEP_REPLY.size}")
    return StepReply(*STEP_REPLY.unpack(data))


def decode_reset_reply(data: bytes):
    if len(data) < RESET_REPLY_HEAD.size:
        raise ServiceError(f"reset reply of {len(data)} bytes")
    (status,) = RESET_REPLY_HEAD.unpack_from(data)
    return status, data[RESET_REPLY_HEAD.size:].decode("utf-8")


def wait_for_queryables(queriers, timeout: float) -> None:
    """Waits (up to `timeout` s) until every querier knows of a matching queryable.

    A querier declared a moment ago may not know yet of the queryables its router
    has, and a query it sends then ends at once without a reply
    (eclipse-zenoh/zenoh#2767). Past the timeout it returns all the same, and the
    first request fails with its own error.
    """
    deadline = time.monotonic() + timeout
    while not all(q.matching_status.matching for q in queriers) and time.monotonic() < deadline:
        time.sleep(0.001)


class AdrcZenohClient:
    """One controller instance reached over zenoh (client mode, no multicast scouting)."""

    def __init__(self, endpoint: str, instance: str, timeout: float = 2.0):
        self.instance = instance
        self.timeout = timeout
        config = zenoh.Config()
        config.insert_json5("mode", '"client"')
        config.insert_json5("connect/endpoints", json.dumps([endpoint]))
        config.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(config)
        alive = f"{PREFIX}/{instance}/alive"
        if not list(self.session.liveliness().get(alive, timeout=timeout)):
            self.session.close()
            raise ServiceError(f"no liveliness token {alive}: instance {instance} is not served at {endpoint}")
        options = dict(
            timeout=timeout,
            consolidation=zenoh.ConsolidationMode.NONE,
            express=True,
            target=zenoh.QueryTarget.BEST_MATCHING,
        )
        self._step = self.session.declare_querier(f"{PREFIX}/{instance}/step", **options)
        self._reset = self.session.declare_querier(f"{PREFIX}/{instance}/reset", **options)
        wait_for_queryables((self._step, self._reset), timeout)

    def _ask(self, querier, payload: bytes) -> bytes:
        for reply in querier.get(payload=payload):
            if reply.ok is None:
                raise ServiceError(f"zenoh error reply: {reply.err.payload.to_bytes()!r}")
            return reply.ok.payload.to_bytes()
        raise ServiceError(f"no reply within {self.timeout} s: the service is gone or unreachable")

    def reset_raw(self, payload: bytes):
        """Sends any reset payload; returns (status, message)."""
        return decode_reset_reply(self._ask(self._reset, payload))

    def reset(self, controller: Optional[dict] = None, trajectory: Optional[dict] = None) -> str:
        """Starts a session: empty payload for the defaults, else JSON with the
        [controller] / [trajectory] tables of the experiment's TOML config."""
        params = {}
        if controller is not None:
            params["controller"] = controller
        if trajectory is not None:
            params["trajectory"] = trajectory
        payload = json.dumps(params).encode("utf-8") if params else b""
        status, message = self.reset_raw(payload)
        if status != 0:
            raise ServiceError(f"reset refused: {STATUS.get(status, 'unknown')} ({status}): {message}", status)
        return message

    def step_raw(self, payload: bytes) -> StepReply:
        """Sends any bytes as a step request; returns the reply whatever its status."""
        return decode_step_reply(self._ask(self._step, payload))

    def step(self, seq: int, t: float, theta1: float, theta2: float) -> StepReply:
        """Sample seq: t must be seq x sample time (1 ms by default)."""
        reply = self.step_raw(encode_step(seq, t, theta1, theta2))
        if reply.status != 0:
            raise ServiceError(f"step {seq} refused: {STATUS.get(reply.status, 'unknown')} ({reply.status})", reply.status)
        if reply.seq != seq:
            raise ServiceError(f"reply for seq {reply.seq} instead of {seq}")
        return reply

    def close(self):
        self._step.undeclare()
        self._reset.undeclare()
        self.session.close()


# --- Protocol v2 (docs/PROTOCOL.md §8) -------------------------------------------
#
# A session belongs to the client whose reset started it (the reset reply carries
# its id, every step carries it back), every step carries the torque the rig
# actually applied over the previous sample, and a step whose reply was lost can
# be sent again byte for byte (safe retry).
#
#     client = AdrcZenohClientV2("tcp/127.0.0.1:7447", "rig1")
#     session, message = client.reset()
#     applied = 0.0                       # ignored at k = 0
#     for k in range(n):
#         reply = client.step(k, k * 1e-3, theta1, theta2, applied)
#         applied = apply_torque(reply.tau1)   # what the rig really applied
#     client.close()
#
# A rig that must not wait past its deadline uses send_step / receive_step
# (pendubot_plant.run_rig is such a loop).

PROTOCOL_VERSION_V2 = 2
PREFIX_V2 = "pendubot/adrc/v2"

# Step request v2, 48 bytes, little-endian: session u64, seq u64, t f64,
# theta1 f64, theta2 f64, applied_tau1 f64 (the torque applied over sample k - 1).
STEP_REQUEST_V2 = struct.Struct("<QQdddd")
# Step reply v2, 64 bytes, little-endian: session u64, seq u64, status u64, tau1,
# flat_output, flat_reference, tracking_error, disturbance_estimate (all f64).
STEP_REPLY_V2 = struct.Struct("<QQQddddd")
# Reset reply v2: status u64, session u64 (0 on error), then a UTF-8 message.
RESET_REPLY_V2_HEAD = struct.Struct("<QQ")
# Session ids are 1 to 2^53 - 1; 0 is "no session" (replies to undecodable requests).
SESSION_NONE = 0


class StepReplyV2(NamedTuple):
    session: int
    seq: int
    status: int
    tau1: float
    flat_output: float
    flat_reference: float
    tracking_error: float
    disturbance_estimate: float


def encode_step_v2(session: int, seq: int, t: float, theta1: float, theta2: float, applied_tau1: float) -> bytes:
    return STEP_REQUEST_V2.pack(session, seq, t, theta1, theta2, applied_tau1)


def decode_step_reply_v2(data: bytes) -> StepReplyV2:
    if len(data) != STEP_REPLY_V2.size:
        raise ServiceError(f"v2 step reply of {len(data)} bytes instead of {STEP_REPLY_V2.size}")
    return StepReplyV2(*STEP_REPLY_V2.unpack(data))


def decode_reset_reply_v2(data: bytes):
    """Returns (status, session, message)."""
    if len(data) < RESET_REPLY_V2_HEAD.size:
        raise ServiceError(f"v2 reset reply of {len(data)} bytes")
    status, session = RESET_REPLY_V2_HEAD.unpack_from(data)
    return status, session, data[RESET_REPLY_V2_HEAD.size:].decode("utf-8")


def encode_reset_v2(params: Optional[dict] = None, session: Optional[int] = None, takeover: bool = False) -> bytes:
    """The reset payload of §8.4: `params` is the JSON object of §2.3 (keys
    `version`, `controller`, `trajectory`); `session` the id of the session to
    replace; `takeover` replaces whatever session is live. Empty when all are absent."""
    body = dict(params or {})
    if session is not None:
        body["session"] = session
    if takeover:
        body["takeover"] = True
    return json.dumps(body).encode("utf-8") if body else b""


class AdrcZenohClientV2:
    """One controller instance reached over zenoh with protocol v2 (client mode,
    no multicast scouting; the same QoS and consolidation as the v1 client)."""

    def __init__(self, endpoint: str, instance: str, timeout: float = 2.0):
        self.instance = instance
        self.timeout = timeout
        # The id of the session this client started (None before a reset).
        self.session_id: Optional[int] = None
        config = zenoh.Config()
        config.insert_json5("mode", '"client"')
        config.insert_json5("connect/endpoints", json.dumps([endpoint]))
        config.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(config)
        alive = f"{PREFIX_V2}/{instance}/alive"
        if not list(self.session.liveliness().get(alive, timeout=timeout)):
            self.session.close()
            raise ServiceError(f"no liveliness token {alive}: instance {instance} is not served with protocol v2 at {endpoint}")
        options = dict(
            timeout=timeout,
            consolidation=zenoh.ConsolidationMode.NONE,
            express=True,
            target=zenoh.QueryTarget.BEST_MATCHING,
        )
        self._step = self.session.declare_querier(f"{PREFIX_V2}/{instance}/step", **options)
        self._reset = self.session.declare_querier(f"{PREFIX_V2}/{instance}/reset", **options)
        wait_for_queryables((self._step, self._reset), timeout)
        # Replies of send_step, (arrival time.monotonic(), payload bytes or None, error bytes or None).
        self._replies: "queue.Queue" = queue.Queue()
        # When the reply receive_step returned last arrived (time.monotonic()).
        self.last_arrival: Optional[float] = None
        # send_step's replies are queued by zenoh's own receiving thread: a plain
        # Python callable would be run by a Python thread of zenoh's instead, one
        # more hand-over that costs milliseconds on a loaded host (`indirect` is
        # marked unstable in eclipse-zenoh 1.10; without it, the plain callable).
        try:
            self._reply_handler = zenoh.handlers.Callback(self._on_reply, indirect=False)
        except (AttributeError, TypeError):
            self._reply_handler = self._on_reply

    def _ask(self, querier, payload: bytes) -> bytes:
        for reply in querier.get(payload=payload):
            if reply.ok is None:
                raise ServiceError(f"zenoh error reply: {reply.err.payload.to_bytes()!r}")
            return reply.ok.payload.to_bytes()
        raise ServiceError(f"no reply within {self.timeout} s: the service is gone or unreachable")

    # --- reset ---------------------------------------------------------------

    def reset_raw(self, payload: bytes):
        """Sends any reset payload; returns (status, session, message)."""
        return decode_reset_reply_v2(self._ask(self._reset, payload))

    def reset(self, params: Optional[dict] = None, session: Optional[int] = None, takeover: bool = False):
        """Starts a session; returns (session_id, message). `session` is the id of
        the live session to replace (pass `client.session_id` to restart your own),
        `takeover=True` replaces any live session. Refused: ServiceError with the
        status (10 busy, 11 wrong_session, 8, 9, ...); the live session goes on."""
        status, session_id, message = self.reset_raw(encode_reset_v2(params, session, takeover))
        if status != 0:
            raise ServiceError(f"reset refused: {STATUS.get(status, 'unknown')} ({status}): {message}", status)
        if session_id == SESSION_NONE:
            raise ServiceError(f"reset succeeded without a session id: {message}")
        self.session_id = session_id
        self._drain()
        return session_id, message

    # --- blocking step -------------------------------------------------------

    def step_bytes(self, payload: bytes) -> bytes:
        """Sends any bytes as a v2 step request; returns the reply's bytes."""
        return self._ask(self._step, payload)

    def step_raw(self, payload: bytes) -> StepReplyV2:
        """Sends any bytes as a v2 step request; returns the reply whatever its status."""
        return decode_step_reply_v2(self.step_bytes(payload))

    def encode_step(self, seq: int, t: float, theta1: float, theta2: float, applied_tau1: float) -> bytes:
        """The request of sample seq in this client's session."""
        if self.session_id is None:
            raise ServiceError("no session: reset first")
        return encode_step_v2(self.session_id, seq, t, theta1, theta2, applied_tau1)

    def step(self, seq: int, t: float, theta1: float, theta2: float, applied_tau1: float) -> StepReplyV2:
        """Sample seq (t = seq x sample time); applied_tau1 is the torque applied
        over sample seq - 1 (ignored at seq 0). Raises ServiceError on refusal."""
        reply = self.step_raw(self.encode_step(seq, t, theta1, theta2, applied_tau1))
        _check_step_reply(reply, self.session_id, seq)
        return reply

    # --- non-blocking step (a rig) -------------------------------------------

    def _on_reply(self, reply):
        arrived = time.monotonic()
        ok = reply.ok
        if ok is None:
            self._replies.put((arrived, None, reply.err.payload.to_bytes()))
        else:
            self._replies.put((arrived, ok.payload.to_bytes(), None))

    def _drain(self):
        while True:
            try:
                self._replies.get_nowait()
            except queue.Empty:
                return

    def send_step(self, seq: int, t: float, theta1: float, theta2: float, applied_tau1: float) -> None:
        """Sends the request of sample seq and returns at once; its reply is
        queued for receive_step."""
        self._step.get(self._reply_handler, payload=self.encode_step(seq, t, theta1, theta2, applied_tau1))

    def receive_step(self, seq: int, deadline: float) -> Optional[StepReplyV2]:
        """The reply to sample seq of this session if it arrives by `deadline`
        (a time.monotonic() value), whatever its status; else None. Replies to
        earlier samples (late ones) and to other sessions are dropped."""
        while True:
            remaining = deadline - time.monotonic()
            try:
                if remaining > 0:
                    arrived, data, err = self._replies.get(timeout=remaining)
                else:
                    arrived, data, err = self._replies.get_nowait()
            except queue.Empty:
                return None
            if arrived > deadline:
                # Too late for seq; put back nothing: a reply to seq that comes
                # after its deadline is as good as lost to the rig.
                if data is not None and len(data) == STEP_REPLY_V2.size:
                    late = STEP_REPLY_V2.unpack(data)
                    if late[1] == seq and late[0] == self.session_id:
                        return None
                continue
            if data is None:
                raise ServiceError(f"zenoh error reply: {err!r}")
            reply = decode_step_reply_v2(data)
            if reply.session == self.session_id and reply.seq == seq:
                self.last_arrival = arrived
                return reply
            # A late reply to an earlier sample, or to an earlier session: dropped.

    def close(self):
        self._step.undeclare()
        self._reset.undeclare()
        self.session.close()


def _check_step_reply(reply: StepReplyV2, session: Optional[int], seq: int) -> None:
    if reply.status != 0:
        raise ServiceError(f"step {seq} refused: {STATUS.get(reply.status, 'unknown')} ({reply.status})", reply.status)
    if reply.seq != seq or reply.session != session:
        raise ServiceError(f"reply for session {reply.session} seq {reply.seq} instead of session {session} seq {seq}")


if __name__ == "__main__":
    import sys

    endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
    instance = sys.argv[2] if len(sys.argv) > 2 else "default"
    client = AdrcZenohClient(endpoint, instance)
    print(client.reset())
    for k in range(1000):
        r = client.step(k, k * 1e-3, 1.5707963267948966, 0.0)
    print(f"1000 steps at rest upright, last torque {r.tau1}")
    client.close()
