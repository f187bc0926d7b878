//! The reset payload of protocol v1: empty for the defaults, or UTF-8 JSON
//! `{"version": 1, "controller": {...}, "trajectory": {...}}` where every key is
//! optional and `controller` / `trajectory` have exactly the shape of the
//! `\[controller\]` and `\[trajectory\]` tables of the experiment's TOML config
//! (`adrc::ControllerConfig`, `adrc::Schedule`). Unknown keys are refused.

use adrc::{ControllerConfig, Schedule};
use serde::{Deserialize, Serialize};

use crate::status::Status;
use crate::wire::{MAX_RESET_LEN, PROTOCOL_VERSION};

/// The parameters of a session, as sent in a reset.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResetParameters {
    /// Protocol version the client speaks; absent means 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<u64>,
    /// The controller; absent, the paper's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerConfig>,
    /// The reference schedule; absent, the paper's for the controller's model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<Schedule>,
}

/// Why a reset payload cannot start a session.
#[derive(Debug, Clone, PartialEq)]
pub struct ResetError {
    /// `MalformedReset`, `UnsupportedVersion` or `InvalidParameters`.
    pub status: Status,
    /// The reason, naming the key where there is one.
    pub message: String,
}

impl ResetParameters {
    /// The payload bytes: empty when everything is default, JSON otherwise.
    pub fn encode(&self) -> Vec<u8> {
        if *self == Self::default() {
            Vec::new()
        } else {
            serde_json::to_vec(self).expect("reset parameters serialise to JSON")
        }
    }

    /// Reads a payload (empty = defaults); at most [`MAX_RESET_LEN`] bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, ResetError> {
        if bytes.len() > MAX_RESET_LEN {
            return Err(ResetError {
                status: Status::MalformedReset,
                message: format!(
                    "reset payload of {} bytes is longer than {MAX_RESET_LEN}",
                    bytes.len()
                ),
            });
        }
        if bytes.iter().all(u8::is_ascii_whitespace) {
            return Ok(Self::default());
        }
        let text = std::str::from_utf8(bytes).map_err(|e| ResetError {
            status: Status::MalformedReset,
            message: format!("reset payload is not UTF-8: {e}"),
        })?;
        let params: Self = serde_json::from_str(text).map_err(|e| ResetError {
            status: Status::MalformedReset,
            message: format!("reset payload is not the documented JSON: {e}"),
        })?;
        match params.version {
            None | Some(PROTOCOL_VERSION) => Ok(params),
            Some(v) => Err(ResetError {
                status: Status::UnsupportedVersion,
                message: format!(
                    "protocol version {v} is not supported; this server speaks {PROTOCOL_VERSION}"
                ),
            }),
        }
    }

    /// The controller configuration and schedule in force.
    pub fn resolve(&self) -> (ControllerConfig, Schedule) {
        let config = self.controller.clone().unwrap_or_default();
        let schedule = self
            .trajectory
            .clone()
            .unwrap_or_else(|| Schedule::paper(&config.model.betas()));
        (config, schedule)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_is_default_and_round_trips() {
        assert_eq!(ResetParameters::decode(b"").unwrap(), ResetParameters::default());
        assert!(ResetParameters::default().encode().is_empty());
        let p = ResetParameters {
            version: Some(1),
            controller: Some(ControllerConfig {
                torque_limit: Some(2.0),
                ..ControllerConfig::default()
            }),
            trajectory: Some(Schedule::constant(0.1)),
        };
        assert_eq!(ResetParameters::decode(&p.encode()).unwrap(), p);
    }

    #[test]
    fn bad_payloads_are_named() {
        let e = ResetParameters::decode(b"{\"version\": 2}").unwrap_err();
        assert_eq!(e.status, Status::UnsupportedVersion);
        let e = ResetParameters::decode(b"{\"controler\": {}}").unwrap_err();
        assert_eq!(e.status, Status::MalformedReset);
        assert!(e.message.contains("controler"), "{}", e.message);
        let e = ResetParameters::decode(&[0xff, 0xfe]).unwrap_err();
        assert_eq!(e.status, Status::MalformedReset);
        let e = ResetParameters::decode(&vec![b' '; MAX_RESET_LEN + 1]).unwrap_err();
        assert_eq!(e.status, Status::MalformedReset);
        assert!(e.message.contains("longer than 65536"), "{}", e.message);
        // Nesting deeper than serde_json's limit is an error, not a stack overflow.
        let deep = format!("{{\"trajectory\": {}{}}}", "[".repeat(20_000), "]".repeat(20_000));
        assert_eq!(
            ResetParameters::decode(deep.as_bytes()).unwrap_err().status,
            Status::MalformedReset
        );
    }
}
