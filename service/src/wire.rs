//! The wire types of protocols v1 and v2 (docs/PROTOCOL.md), declared once here.
//!
//! Both are `#[repr(C)]` structs of 8-byte fields, so their in-memory layout on a
//! little-endian machine is the wire layout. Over zenoh they are encoded with serde
//! and postcard, the integers as fixed-width little-endian (`postcard::fixint::le`;
//! postcard writes `f64` as 8 little-endian bytes), which gives exactly the
//! documented bytes. Over iceoryx2 the same structs travel zero-copy
//! ([`ZeroCopySend`] with explicit type names).

use adrc::interface::OUTPUT_COUNT;
use adrc::Sample;
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::status::Status;

/// The protocol version this crate speaks (the `v1` of the key expressions).
pub const PROTOCOL_VERSION: u64 = 1;
/// Size of a step request on the wire (bytes).
pub const STEP_REQUEST_LEN: usize = 32;
/// Size of a step reply on the wire (bytes).
pub const STEP_REPLY_LEN: usize = 56;
/// The `seq` of a reply to a request too short or too long to read a `seq` from.
pub const SEQ_UNKNOWN: u64 = u64::MAX;
/// Largest reset payload (bytes), over either transport; a longer one is
/// `malformed_reset`. A reset reply is never longer either: its message is at
/// most [`MAX_RESET_MESSAGE_LEN`] bytes.
pub const MAX_RESET_LEN: usize = 64 * 1024;
/// Largest message of a reset reply (bytes of UTF-8); a longer one is cut at a
/// character boundary and ends with `...`.
pub const MAX_RESET_MESSAGE_LEN: usize = 1024;

/// A step request: the measurement of sample `seq` (32 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("pendubot_adrc_v1::StepRequest")]
#[repr(C)]
pub struct StepRequest {
    /// Sample index k: 0, 1, 2, ... after a reset (bytes 0..8, u64).
    #[serde(with = "postcard::fixint::le")]
    pub seq: u64,
    /// t_k = k × sample_time (s) (bytes 8..16, f64).
    pub t: f64,
    /// Measured θ1 (rad), from the horizontal; upright is π/2 (bytes 16..24, f64).
    pub theta1: f64,
    /// Measured θ2 (rad), link 2 relative to link 1 (bytes 24..32, f64).
    pub theta2: f64,
}

/// A step reply: the controller's answer for sample `seq` (56 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("pendubot_adrc_v1::StepReply")]
#[repr(C)]
pub struct StepReply {
    /// The request's `seq`, or [`SEQ_UNKNOWN`] (bytes 0..8, u64).
    #[serde(with = "postcard::fixint::le")]
    pub seq: u64,
    /// A [`Status`] code; 0 is success (bytes 8..16, u64).
    #[serde(with = "postcard::fixint::le")]
    pub status: u64,
    /// Torque τ1 (N·m); 0 unless status is 0 (bytes 16..24, f64).
    pub tau1: f64,
    /// Flat output f_δ (rad) (bytes 24..32, f64).
    pub flat_output: f64,
    /// Reference f*(t_k) (rad) (bytes 32..40, f64).
    pub flat_reference: f64,
    /// Tracking error e_f0 = f_δ − f* (rad) (bytes 40..48, f64).
    pub tracking_error: f64,
    /// ẑ1, the ESO's total-disturbance estimate (rad/s⁴) (bytes 48..56, f64).
    pub disturbance_estimate: f64,
}

const _: () = assert!(std::mem::size_of::<StepRequest>() == STEP_REQUEST_LEN);
const _: () = assert!(std::mem::size_of::<StepReply>() == STEP_REPLY_LEN);

impl StepRequest {
    /// The 32 wire bytes.
    pub fn encode(&self) -> [u8; STEP_REQUEST_LEN] {
        let mut out = [0u8; STEP_REQUEST_LEN];
        let used = postcard::to_slice(self, &mut out)
            .expect("a step request is 32 bytes")
            .len();
        debug_assert_eq!(used, STEP_REQUEST_LEN);
        out
    }

    /// Reads a request; `Err(BadLength)` unless `bytes` is exactly 32 bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, Status> {
        if bytes.len() != STEP_REQUEST_LEN {
            return Err(Status::BadLength);
        }
        postcard::from_bytes(bytes).map_err(|_| Status::BadLength)
    }
}

impl StepReply {
    /// The success reply to `seq` carrying `sample`'s signals.
    pub fn ok(seq: u64, sample: &Sample) -> Self {
        let [tau1, flat_output, flat_reference, tracking_error, disturbance_estimate] = sample.to_array();
        Self {
            seq,
            status: Status::Ok.code(),
            tau1,
            flat_output,
            flat_reference,
            tracking_error,
            disturbance_estimate,
        }
    }

    /// The signals of the reply, as the controller's [`Sample`].
    pub fn sample(&self) -> Sample {
        Sample::from_array(self.signals())
    }

    /// The signals in the order of `adrc::interface::OUTPUTS` (and of the wire).
    pub fn signals(&self) -> [f64; OUTPUT_COUNT] {
        [
            self.tau1,
            self.flat_output,
            self.flat_reference,
            self.tracking_error,
            self.disturbance_estimate,
        ]
    }

    /// An error reply: τ = 0 and every signal 0.
    pub fn error(seq: u64, status: Status) -> Self {
        Self {
            seq,
            status: status.code(),
            ..Self::default()
        }
    }

    /// The 56 wire bytes.
    pub fn encode(&self) -> [u8; STEP_REPLY_LEN] {
        let mut out = [0u8; STEP_REPLY_LEN];
        let used = postcard::to_slice(self, &mut out)
            .expect("a step reply is 56 bytes")
            .len();
        debug_assert_eq!(used, STEP_REPLY_LEN);
        out
    }

    /// Reads a reply; `None` unless `bytes` is exactly 56 bytes.
    pub fn decode(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != STEP_REPLY_LEN {
            return None;
        }
        postcard::from_bytes(bytes).ok()
    }

    /// The status, `None` for a code this version does not know.
    pub fn status(&self) -> Option<Status> {
        Status::from_code(self.status)
    }
}

/// A reset reply: `status: u64` little-endian, then a UTF-8 message (docs/PROTOCOL.md).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResetReply {
    /// A [`Status`] code.
    pub status: u64,
    /// What happened, for people.
    pub message: String,
}

impl ResetReply {
    /// A reply with `status` and `message`, the message cut to
    /// [`MAX_RESET_MESSAGE_LEN`] bytes.
    pub fn new(status: Status, message: impl Into<String>) -> Self {
        let mut message = message.into();
        if message.len() > MAX_RESET_MESSAGE_LEN {
            const ELLIPSIS: &str = "...";
            let mut end = MAX_RESET_MESSAGE_LEN - ELLIPSIS.len();
            while !message.is_char_boundary(end) {
                end -= 1;
            }
            message.truncate(end);
            message.push_str(ELLIPSIS);
        }
        Self {
            status: status.code(),
            message,
        }
    }

    /// The wire bytes: 8 bytes of status, then the message.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(8 + self.message.len());
        out.extend_from_slice(&self.status.to_le_bytes());
        out.extend_from_slice(self.message.as_bytes());
        out
    }

    /// Reads a reply; `None` if it is shorter than 8 bytes or the message is not UTF-8.
    pub fn decode(bytes: &[u8]) -> Option<Self> {
        let (head, text) = bytes.split_at_checked(8)?;
        Some(Self {
            status: u64::from_le_bytes(head.try_into().ok()?),
            message: String::from_utf8(text.to_vec()).ok()?,
        })
    }
}

/// A protocol version the server can serve (`pendubot-adrc-service --protocols`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Protocol {
    /// Version 1: `pendubot/adrc/v1/...` (§1–§7 of docs/PROTOCOL.md).
    V1,
    /// Version 2: `pendubot/adrc/v2/...`, sessions with an id, the applied
    /// torque, safe retry (§8).
    V2,
}

impl Protocol {
    /// Every protocol, oldest first.
    pub const ALL: [Protocol; 2] = [Protocol::V1, Protocol::V2];

    /// The version number (the `vN` of the names, a reset's `version`).
    pub fn version(self) -> u64 {
        match self {
            Protocol::V1 => 1,
            Protocol::V2 => 2,
        }
    }

    /// `v1` or `v2`, as `--protocols` takes it.
    pub fn tag(self) -> &'static str {
        match self {
            Protocol::V1 => "v1",
            Protocol::V2 => "v2",
        }
    }

    /// The prefix of every name: `pendubot/adrc/v1` or `pendubot/adrc/v2`.
    pub fn prefix(self) -> &'static str {
        match self {
            Protocol::V1 => names::PREFIX,
            Protocol::V2 => names::PREFIX_V2,
        }
    }

    /// `<prefix>/<instance>/step`.
    pub fn step(self, instance: &str) -> String {
        format!("{}/{instance}/step", self.prefix())
    }

    /// `<prefix>/<instance>/reset`.
    pub fn reset(self, instance: &str) -> String {
        format!("{}/{instance}/reset", self.prefix())
    }

    /// `<prefix>/<instance>/alive` (zenoh liveliness token).
    pub fn alive(self, instance: &str) -> String {
        format!("{}/{instance}/alive", self.prefix())
    }

    /// Reads a `--protocols` list such as `v1,v2` (each once, at least one).
    pub fn parse_list(text: &str) -> Result<Vec<Protocol>, String> {
        let mut list = Vec::new();
        for part in text.split(',').map(str::trim) {
            let p = Self::ALL
                .into_iter()
                .find(|p| p.tag() == part)
                .ok_or_else(|| format!("unknown protocol {part:?}: give v1, v2 or v1,v2"))?;
            if list.contains(&p) {
                return Err(format!("protocol {part} is given twice"));
            }
            list.push(p);
        }
        list.sort();
        Ok(list)
    }
}

/// Size of a v2 step request on the wire (bytes).
pub const STEP_REQUEST_V2_LEN: usize = 48;
/// Size of a v2 step reply on the wire (bytes).
pub const STEP_REPLY_V2_LEN: usize = 64;
/// Size of the head of a v2 reset reply (status, session), before the message.
pub const RESET_REPLY_V2_HEAD_LEN: usize = 16;

/// A v2 step request: the measurement of sample `seq` of session `session`, and
/// the torque the rig applied over sample `seq − 1` (48 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("pendubot_adrc_v2::StepRequest")]
#[repr(C)]
pub struct StepRequestV2 {
    /// The session id of the reset reply (bytes 0..8, u64).
    #[serde(with = "postcard::fixint::le")]
    pub session: u64,
    /// Sample index k (bytes 8..16, u64).
    #[serde(with = "postcard::fixint::le")]
    pub seq: u64,
    /// t_k = k × sample_time (s) (bytes 16..24, f64).
    pub t: f64,
    /// Measured θ1 (rad) (bytes 24..32, f64).
    pub theta1: f64,
    /// Measured θ2 (rad) (bytes 32..40, f64).
    pub theta2: f64,
    /// The torque τ1 (N·m) the rig applied over sample k − 1; ignored at k = 0
    /// (bytes 40..48, f64).
    pub applied_tau1: f64,
}

/// A v2 step reply (64 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("pendubot_adrc_v2::StepReply")]
#[repr(C)]
pub struct StepReplyV2 {
    /// The request's session id, 0 if it could not be decoded (bytes 0..8, u64).
    #[serde(with = "postcard::fixint::le")]
    pub session: u64,
    /// The request's `seq`, or [`SEQ_UNKNOWN`] (bytes 8..16, u64).
    #[serde(with = "postcard::fixint::le")]
    pub seq: u64,
    /// A [`Status`] code; 0 is success (bytes 16..24, u64).
    #[serde(with = "postcard::fixint::le")]
    pub status: u64,
    /// Torque τ1 (N·m); 0 unless status is 0 (bytes 24..32, f64).
    pub tau1: f64,
    /// Flat output f_δ (rad) (bytes 32..40, f64).
    pub flat_output: f64,
    /// Reference f*(t_k) (rad) (bytes 40..48, f64).
    pub flat_reference: f64,
    /// Tracking error e_f0 (rad) (bytes 48..56, f64).
    pub tracking_error: f64,
    /// ẑ1 (rad/s⁴) (bytes 56..64, f64).
    pub disturbance_estimate: f64,
}

const _: () = assert!(std::mem::size_of::<StepRequestV2>() == STEP_REQUEST_V2_LEN);
const _: () = assert!(std::mem::size_of::<StepReplyV2>() == STEP_REPLY_V2_LEN);

impl StepRequestV2 {
    /// The 48 wire bytes.
    pub fn encode(&self) -> [u8; STEP_REQUEST_V2_LEN] {
        let mut out = [0u8; STEP_REQUEST_V2_LEN];
        postcard::to_slice(self, &mut out).expect("a v2 step request is 48 bytes");
        out
    }

    /// Reads a request; `Err(BadLength)` unless `bytes` is exactly 48 bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, Status> {
        if bytes.len() != STEP_REQUEST_V2_LEN {
            return Err(Status::BadLength);
        }
        postcard::from_bytes(bytes).map_err(|_| Status::BadLength)
    }

    /// Whether `other` is this request to the bit (a safe retry).
    pub fn same_bits(&self, other: &Self) -> bool {
        self.encode() == other.encode()
    }
}

impl StepReplyV2 {
    /// The success reply to `request` carrying `sample`'s signals.
    pub fn ok(request: &StepRequestV2, sample: &Sample) -> Self {
        let [tau1, flat_output, flat_reference, tracking_error, disturbance_estimate] = sample.to_array();
        Self {
            session: request.session,
            seq: request.seq,
            status: Status::Ok.code(),
            tau1,
            flat_output,
            flat_reference,
            tracking_error,
            disturbance_estimate,
        }
    }

    /// An error reply: τ = 0 and every signal 0.
    pub fn error(session: u64, seq: u64, status: Status) -> Self {
        Self {
            session,
            seq,
            status: status.code(),
            ..Self::default()
        }
    }

    /// The signals of the reply, as the controller's [`Sample`].
    pub fn sample(&self) -> Sample {
        Sample::from_array([
            self.tau1,
            self.flat_output,
            self.flat_reference,
            self.tracking_error,
            self.disturbance_estimate,
        ])
    }

    /// The 64 wire bytes.
    pub fn encode(&self) -> [u8; STEP_REPLY_V2_LEN] {
        let mut out = [0u8; STEP_REPLY_V2_LEN];
        postcard::to_slice(self, &mut out).expect("a v2 step reply is 64 bytes");
        out
    }

    /// Reads a reply; `None` unless `bytes` is exactly 64 bytes.
    pub fn decode(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != STEP_REPLY_V2_LEN {
            return None;
        }
        postcard::from_bytes(bytes).ok()
    }
}

/// A v2 reset reply: `status: u64`, `session: u64` (little-endian), then a UTF-8
/// message (docs/PROTOCOL.md §8.5).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResetReplyV2 {
    /// A [`Status`] code.
    pub status: u64,
    /// The new session's id; 0 on error.
    pub session: u64,
    /// What happened, for people.
    pub message: String,
}

impl ResetReplyV2 {
    /// The reply of a v1 reply's status and message with `session`.
    pub fn new(reply: ResetReply, session: u64) -> Self {
        Self {
            status: reply.status,
            session,
            message: reply.message,
        }
    }

    /// The wire bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(RESET_REPLY_V2_HEAD_LEN + self.message.len());
        out.extend_from_slice(&self.status.to_le_bytes());
        out.extend_from_slice(&self.session.to_le_bytes());
        out.extend_from_slice(self.message.as_bytes());
        out
    }

    /// Reads a reply; `None` if it is shorter than 16 bytes or the message is not UTF-8.
    pub fn decode(bytes: &[u8]) -> Option<Self> {
        let (head, text) = bytes.split_at_checked(RESET_REPLY_V2_HEAD_LEN)?;
        Some(Self {
            status: u64::from_le_bytes(head[..8].try_into().ok()?),
            session: u64::from_le_bytes(head[8..].try_into().ok()?),
            message: String::from_utf8(text.to_vec()).ok()?,
        })
    }
}

/// Names of the endpoints of one instance, the same under both transports.
pub mod names {
    /// The common prefix of every key expression and service name of protocol v1.
    pub const PREFIX: &str = "pendubot/adrc/v1";
    /// The common prefix of every key expression and service name of protocol v2.
    pub const PREFIX_V2: &str = "pendubot/adrc/v2";

    /// `pendubot/adrc/v1/<instance>/step`.
    pub fn step(instance: &str) -> String {
        super::Protocol::V1.step(instance)
    }

    /// `pendubot/adrc/v1/<instance>/reset`.
    pub fn reset(instance: &str) -> String {
        super::Protocol::V1.reset(instance)
    }

    /// `pendubot/adrc/v1/<instance>/alive` (zenoh liveliness token).
    pub fn alive(instance: &str) -> String {
        super::Protocol::V1.alive(instance)
    }

    /// The longest instance name (characters).
    pub const MAX_INSTANCE_LEN: usize = 64;

    /// An instance name that is not 1 to [`MAX_INSTANCE_LEN`] characters of
    /// `A-Z a-z 0-9 _ -`.
    #[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
    #[error(
        "invalid instance name {name:?}: use 1 to {max} characters of A-Z, a-z, 0-9, '_' and '-'",
        max = MAX_INSTANCE_LEN
    )]
    pub struct InvalidInstanceName {
        /// The name as given.
        pub name: String,
    }

    /// A list of instances that one server cannot serve.
    #[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
    pub enum InvalidInstances {
        /// A name that is no instance name.
        #[error(transparent)]
        Name(#[from] InvalidInstanceName),
        /// A name given more than once.
        #[error(
            "instance {0:?} is given more than once: each instance is served once, with its own session"
        )]
        Duplicate(String),
    }

    /// Checks the instances of one server: each a valid name ([`validate_instance`]),
    /// none twice.
    pub fn validate_instances<S: AsRef<str>>(instances: &[S]) -> Result<(), InvalidInstances> {
        let mut seen = std::collections::HashSet::new();
        for name in instances.iter().map(AsRef::as_ref) {
            validate_instance(name)?;
            if !seen.insert(name) {
                return Err(InvalidInstances::Duplicate(name.to_owned()));
            }
        }
        Ok(())
    }

    /// Checks an instance name: 1 to [`MAX_INSTANCE_LEN`] characters of `A-Z a-z 0-9 _ -`, so that it
    /// is one plain chunk of a key expression and of an iceoryx2 service name.
    pub fn validate_instance(name: &str) -> Result<(), InvalidInstanceName> {
        let ok = !name.is_empty()
            && name.len() <= MAX_INSTANCE_LEN
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if ok {
            Ok(())
        } else {
            Err(InvalidInstanceName {
                name: name.to_owned(),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v2_layouts_are_the_documented_bytes() {
        let r = StepRequestV2 {
            session: 0x1122_3344_5566_7788,
            seq: 5,
            t: 0.005,
            theta1: 1.5,
            theta2: -0.25,
            applied_tau1: 0.125,
        };
        let b = r.encode();
        assert_eq!(b[..8], 0x1122_3344_5566_7788u64.to_le_bytes());
        assert_eq!(b[8..16], 5u64.to_le_bytes());
        assert_eq!(b[40..48], 0.125f64.to_le_bytes());
        assert_eq!(StepRequestV2::decode(&b), Ok(r));
        assert_eq!(StepRequestV2::decode(&b[..47]), Err(Status::BadLength));
        let reply = StepReplyV2::error(9, 5, Status::Busy);
        let e = reply.encode();
        assert_eq!(e[16..24], 10u64.to_le_bytes());
        assert_eq!(StepReplyV2::decode(&e), Some(reply));
        let reset = ResetReplyV2 {
            status: 0,
            session: 42,
            message: "hi".into(),
        };
        assert_eq!(ResetReplyV2::decode(&reset.encode()), Some(reset));
        assert_eq!(Protocol::V2.step("rig1"), "pendubot/adrc/v2/rig1/step");
        assert_eq!(
            Protocol::parse_list("v2, v1"),
            Ok(vec![Protocol::V1, Protocol::V2])
        );
        assert!(Protocol::parse_list("v3").is_err() && Protocol::parse_list("v1,v1").is_err());
    }

    fn hand_built(fields: &[[u8; 8]]) -> Vec<u8> {
        fields.iter().flatten().copied().collect()
    }

    #[test]
    fn step_request_is_the_documented_32_bytes() {
        let r = StepRequest {
            seq: 0x0102_0304_0506_0708,
            t: 1.5,
            theta1: -2.25,
            theta2: f64::MIN_POSITIVE,
        };
        let want = hand_built(&[
            [8, 7, 6, 5, 4, 3, 2, 1],
            1.5f64.to_le_bytes(),
            (-2.25f64).to_le_bytes(),
            f64::MIN_POSITIVE.to_le_bytes(),
        ]);
        assert_eq!(r.encode().as_slice(), want.as_slice());
        assert_eq!(StepRequest::decode(&want), Ok(r));
        // A large seq stays 8 bytes (no varint).
        let big = StepRequest { seq: u64::MAX, ..r };
        assert_eq!(&big.encode()[..8], &[0xff; 8]);
    }

    #[test]
    fn step_reply_is_the_documented_56_bytes() {
        let r = StepReply {
            seq: 300,
            status: 4,
            tau1: 0.125,
            flat_output: -1.0,
            flat_reference: 2.0,
            tracking_error: -3.0,
            disturbance_estimate: 1e300,
        };
        let want = hand_built(&[
            300u64.to_le_bytes(),
            4u64.to_le_bytes(),
            0.125f64.to_le_bytes(),
            (-1.0f64).to_le_bytes(),
            2.0f64.to_le_bytes(),
            (-3.0f64).to_le_bytes(),
            1e300f64.to_le_bytes(),
        ]);
        assert_eq!(r.encode().as_slice(), want.as_slice());
        assert_eq!(StepReply::decode(&want), Some(r));
    }

    #[test]
    fn the_signals_are_the_interface_outputs_in_order() {
        let values = [1.0, 2.0, 3.0, 4.0, 5.0];
        let reply = StepReply::ok(9, &Sample::from_array(values));
        let bytes = reply.encode();
        for (i, v) in values.iter().enumerate() {
            let at = 16 + 8 * i;
            assert_eq!(
                &bytes[at..at + 8],
                &v.to_le_bytes(),
                "{}",
                adrc::interface::OUTPUTS[i].name
            );
        }
        assert_eq!(reply.sample(), Sample::from_array(values));
        // The field names, as serde sees them, are the interface's.
        let json = serde_json::to_string(&reply).unwrap();
        let mut at = 0;
        for name in ["seq", "status"]
            .into_iter()
            .chain(adrc::interface::OUTPUTS.map(|s| s.name))
        {
            let found = json[at..]
                .find(&format!("\"{name}\""))
                .unwrap_or_else(|| panic!("{name} in {json}"));
            at += found + name.len();
        }
    }

    #[test]
    fn in_memory_layout_is_the_wire_layout() {
        let r = StepRequest {
            seq: 7,
            t: 0.007,
            theta1: 1.0,
            theta2: -1.0,
        };
        // SAFETY: StepRequest is repr(C) of four 8-byte plain fields, no padding.
        let raw: [u8; 32] = unsafe { std::mem::transmute(r) };
        if cfg!(target_endian = "little") {
            assert_eq!(raw, r.encode());
        }
    }

    #[test]
    fn wrong_lengths_are_refused() {
        for n in [0, 1, 31, 33, 64] {
            assert_eq!(StepRequest::decode(&vec![0u8; n]), Err(Status::BadLength));
        }
        assert_eq!(StepReply::decode(&[0u8; 55]), None);
    }

    #[test]
    fn reset_reply_round_trips() {
        let r = ResetReply::new(Status::InvalidParameters, "controller.eso.alpha1: must be > 2");
        let bytes = r.encode();
        assert_eq!(&bytes[..8], &9u64.to_le_bytes());
        assert_eq!(ResetReply::decode(&bytes), Some(r));
        assert_eq!(ResetReply::decode(&[1, 2, 3]), None);
        // A long message is cut at a character boundary.
        let long = ResetReply::new(Status::MalformedReset, "é".repeat(MAX_RESET_MESSAGE_LEN));
        assert!(
            long.message.len() <= MAX_RESET_MESSAGE_LEN,
            "{}",
            long.message.len()
        );
        assert!(long.message.ends_with("é..."));
    }

    #[test]
    fn instance_names() {
        assert!(names::validate_instance("rig-1_a").is_ok());
        assert!(names::validate_instance(&"x".repeat(names::MAX_INSTANCE_LEN)).is_ok());
        for bad in ["", "a/b", "a*", "x y", "$a", &"x".repeat(65)] {
            assert!(names::validate_instance(bad).is_err(), "{bad}");
        }
        assert_eq!(
            names::validate_instance("a b").unwrap_err().to_string(),
            "invalid instance name \"a b\": use 1 to 64 characters of A-Z, a-z, 0-9, '_' and '-'"
        );
        assert_eq!(names::step("a"), "pendubot/adrc/v1/a/step");
    }

    #[test]
    fn instance_lists() {
        assert!(names::validate_instances(&["a", "b", "A"]).is_ok());
        assert!(names::validate_instances::<&str>(&[]).is_ok());
        let e = names::validate_instances(&["a", "b", "a"]).unwrap_err();
        assert_eq!(e, names::InvalidInstances::Duplicate("a".into()));
        assert!(e.to_string().contains("\"a\" is given more than once"), "{e}");
        assert!(matches!(
            names::validate_instances(&["a", "a/b"]),
            Err(names::InvalidInstances::Name(_))
        ));
    }
}
