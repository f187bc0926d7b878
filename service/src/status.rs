//! The status codes of protocol v1: one `u64` in every step reply and at the start of
//! every reset reply. docs/PROTOCOL.md lists the same table.

use std::fmt;

/// What became of a request. `Ok` (0) is success; every other value is an error,
/// and then a step reply carries τ = 0 and the session's state is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u64)]
pub enum Status {
    /// 0: success.
    Ok = 0,
    /// 1: the step request is not exactly 32 bytes.
    BadLength = 1,
    /// 2: the reset payload asks for a protocol version other than 1.
    UnsupportedVersion = 2,
    /// 3: no session: no reset yet, or the session was freed after its client went
    /// silent for longer than the server's session timeout.
    NoSession = 3,
    /// 4: `seq` is not the next expected sample index (a gap or a repeat).
    OutOfSequence = 4,
    /// 5: `t` is not `seq × sample_time` within 1e-9 s.
    BadTime = 5,
    /// 6: `t`, `theta1` or `theta2` is NaN or infinite.
    NonFiniteInput = 6,
    /// 7: the controller produced no finite torque (its estimates diverged).
    ControllerFault = 7,
    /// 8: the reset payload is not valid UTF-8 JSON of the documented shape.
    MalformedReset = 8,
    /// 9: the reset parameters are out of range (the message names the key).
    InvalidParameters = 9,
}

impl Status {
    /// Every status, in code order.
    pub const ALL: [Status; 10] = [
        Status::Ok,
        Status::BadLength,
        Status::UnsupportedVersion,
        Status::NoSession,
        Status::OutOfSequence,
        Status::BadTime,
        Status::NonFiniteInput,
        Status::ControllerFault,
        Status::MalformedReset,
        Status::InvalidParameters,
    ];

    /// The wire code.
    pub fn code(self) -> u64 {
        self as u64
    }

    /// The status of a wire code, if it is one.
    pub fn from_code(code: u64) -> Option<Status> {
        Self::ALL.iter().copied().find(|s| s.code() == code)
    }

    /// The stable snake_case name (as in docs/PROTOCOL.md).
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::BadLength => "bad_length",
            Status::UnsupportedVersion => "unsupported_version",
            Status::NoSession => "no_session",
            Status::OutOfSequence => "out_of_sequence",
            Status::BadTime => "bad_time",
            Status::NonFiniteInput => "non_finite_input",
            Status::ControllerFault => "controller_fault",
            Status::MalformedReset => "malformed_reset",
            Status::InvalidParameters => "invalid_parameters",
        }
    }

    /// The name of any wire code, `unknown` for codes this version does not know.
    pub fn name_of(code: u64) -> &'static str {
        Self::from_code(code).map_or("unknown", Status::name)
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({})", self.name(), self.code())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_dense_and_round_trip() {
        for (i, s) in Status::ALL.iter().enumerate() {
            assert_eq!(s.code(), i as u64);
            assert_eq!(Status::from_code(s.code()), Some(*s));
        }
        assert_eq!(Status::from_code(10), None);
        assert_eq!(Status::name_of(99), "unknown");
    }
}
