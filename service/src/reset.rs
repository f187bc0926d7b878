//! The reset payload of protocols v1 and v2: empty for the defaults, or UTF-8 JSON
//! `{"version": 1, "controller": {...}, "trajectory": {...}}` where every key is
//! optional and `controller` / `trajectory` have exactly the shape of the
//! `\[controller\]` and `\[trajectory\]` tables of the experiment's TOML config
//! (`adrc::ControllerConfig`, `adrc::Schedule`). Unknown keys are refused. v2
//! adds `session` and `takeover` (docs/PROTOCOL.md §8.4), which v1 refuses.

use adrc::{ControllerConfig, Schedule};
use serde::{Deserialize, Serialize};

use crate::status::Status;
use crate::wire::{Protocol, MAX_RESET_LEN};

/// The parameters of a session, as sent in a reset.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResetParameters {
    /// Protocol version the client speaks; absent means the one of the key it
    /// is sent to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<u64>,
    /// v2: the id of the live session this reset may replace (its own).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<u64>,
    /// v2: replace whatever session is live (logged by the server).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub takeover: Option<bool>,
    /// v2: end the session `session` and start none (a client that is done).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release: Option<bool>,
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

    /// Reads a v1 payload (empty = defaults); at most [`MAX_RESET_LEN`] bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, ResetError> {
        Self::decode_for(bytes, Protocol::V1)
    }

    /// Whether this reset asks to replace any live session (v2's `takeover`).
    pub fn takes_over(&self) -> bool {
        self.takeover == Some(true)
    }

    /// Reads a payload sent under `protocol`'s key: its `version` must be absent
    /// or that protocol's, and v1 refuses v2's keys.
    pub fn decode_for(bytes: &[u8], protocol: Protocol) -> Result<Self, ResetError> {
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
        let version = protocol.version();
        if let Some(v) = params.version.filter(|v| *v != version) {
            return Err(ResetError {
                status: Status::UnsupportedVersion,
                message: format!(
                    "protocol version {v} is not supported under {}: this key speaks version {version}",
                    protocol.prefix()
                ),
            });
        }
        if protocol == Protocol::V1
            && (params.session.is_some() || params.takeover.is_some() || params.release.is_some())
        {
            return Err(ResetError {
                status: Status::MalformedReset,
                message:
                    "reset payload is not the documented JSON: `session`, `takeover` and `release` are keys \
                          of protocol v2 (pendubot/adrc/v2/...), not of v1"
                        .into(),
            });
        }
        Ok(params)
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
            session: None,
            takeover: None,
            release: None,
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

    #[test]
    fn v2_keys_are_v2s_and_each_key_speaks_its_version() {
        let v2 = br#"{"version": 2, "session": 77, "takeover": true}"#;
        let p = ResetParameters::decode_for(v2, Protocol::V2).unwrap();
        assert_eq!((p.session, p.takes_over()), (Some(77), true));
        assert_eq!(
            ResetParameters::decode_for(v2, Protocol::V1).unwrap_err().status,
            Status::UnsupportedVersion
        );
        let e = ResetParameters::decode_for(br#"{"session": 77}"#, Protocol::V1).unwrap_err();
        assert_eq!(e.status, Status::MalformedReset);
        assert!(e.message.contains("protocol v2"), "{}", e.message);
        assert_eq!(
            ResetParameters::decode_for(br#"{"version": 1}"#, Protocol::V2)
                .unwrap_err()
                .status,
            Status::UnsupportedVersion
        );
        assert!(!ResetParameters::decode_for(b"", Protocol::V2)
            .unwrap()
            .takes_over());
        assert_eq!(
            ResetParameters::decode_for(br#"{"takeover": "yes"}"#, Protocol::V2)
                .unwrap_err()
                .status,
            Status::MalformedReset
        );
    }
}
