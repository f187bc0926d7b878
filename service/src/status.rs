//! The status codes of protocols v1 and v2 (v2 adds 10 to 12): one `u64` in every step reply and at the start of
//! every reset reply, declared once in the table below. docs/PROTOCOL.md lists the
//! same table and tests/python/adrc_zenoh_client.py the same codes and names
//! (`service/tests/declared_once.rs` checks both against [`Status::ALL`]).

use std::fmt;

/// Declares [`Status`] from one table of `code => Variant, "snake_case_name": "doc"`
/// rows: the enum (with the code as its discriminant and `code (name): doc` as each
/// variant's documentation), [`Status::ALL`], [`Status::name`] and
/// [`Status::from_code`].
macro_rules! status_table {
    ($($code:literal => $variant:ident, $name:literal: $doc:literal;)*) => {
        /// What became of a request. `Ok` (0) is success; every other value is an error,
        /// and then a step reply carries τ = 0 and the session's state is unchanged.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u64)]
        pub enum Status {
            $(
                #[doc = concat!(stringify!($code), " (`", $name, "`): ", $doc)]
                $variant = $code,
            )*
        }

        impl Status {
            /// Every status, in the table's order (code order).
            pub const ALL: [Status; [$($code),*].len()] = [$(Status::$variant),*];

            /// The stable snake_case name (as in docs/PROTOCOL.md).
            pub fn name(self) -> &'static str {
                match self {
                    $(Status::$variant => $name,)*
                }
            }

            /// The status of a wire code, if it is one.
            pub fn from_code(code: u64) -> Option<Status> {
                match code {
                    $($code => Some(Status::$variant),)*
                    _ => None,
                }
            }
        }
    };
}

status_table! {
    0 => Ok, "ok": "success.";
    1 => BadLength, "bad_length": "the step request is not exactly 32 bytes.";
    2 => UnsupportedVersion, "unsupported_version": "the reset payload asks for a protocol version other than the \
        one of the key it was sent to (1 under `pendubot/adrc/v1`, 2 under `pendubot/adrc/v2`).";
    3 => NoSession, "no_session": "no session: no reset yet, or the session was freed after its client went \
        silent for longer than the server's session timeout.";
    4 => OutOfSequence, "out_of_sequence": "`seq` is not the next expected sample index (a gap or a repeat).";
    5 => BadTime, "bad_time": "`t` is not `seq × sample_time` within 1e-9 s (the server's \
        `session::STEP_TIME_TOLERANCE_S`).";
    6 => NonFiniteInput, "non_finite_input": "`t`, `theta1` or `theta2` is NaN, ±∞ or (an angle) beyond ±4 turns \
        (8π rad, `adrc::interface::MAX_ABS_ANGLE`): no measurement of a Pendubot.";
    7 => ControllerFault, "controller_fault": "the controller produced no finite torque, output or state (its \
        estimates diverged); nothing changed.";
    8 => MalformedReset, "malformed_reset": "the reset payload is not valid UTF-8 JSON of the documented shape.";
    9 => InvalidParameters, "invalid_parameters": "the reset parameters are out of range (the message names the key).";
    10 => Busy, "busy": "v2: a reset while another client's session is live, without its id or `takeover`; a step of \
        the other protocol than the one that started the live session.";
    11 => WrongSession, "wrong_session": "v2: the request's session id is not the live session's.";
    12 => BadAppliedTorque, "bad_applied_torque": "v2: the step's `applied_tau1` is NaN or ±∞.";
}

impl Status {
    /// The wire code.
    pub fn code(self) -> u64 {
        self as u64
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
        assert_eq!(Status::from_code(Status::ALL.len() as u64), None);
        assert_eq!(Status::name_of(99), "unknown");
        assert_eq!(Status::BadTime.to_string(), "bad_time (5)");
    }

    #[test]
    fn names_are_unique_snake_case() {
        let mut names: Vec<_> = Status::ALL.iter().map(|s| s.name()).collect();
        assert!(names
            .iter()
            .all(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_lowercase() || b == b'_')));
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Status::ALL.len());
    }
}
