"""A client of the Pendubot ADRC service over zenoh, protocol v1 (docs/PROTOCOL.md).

This is the example a rig builder copies: it needs only eclipse-zenoh and the
standard library's `struct`. Every byte on the wire is spelled out below.

    client = AdrcZenohClient("tcp/127.0.0.1:7447", "rig1")
    client.reset()                      # empty payload: the paper's controller
    for k in range(n):
        reply = client.step(k, k * 1e-3, theta1, theta2)
        apply_torque(reply.tau1)
    client.close()
"""

import json
import struct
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
