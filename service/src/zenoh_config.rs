//! zenoh configuration shared by the server and the client: an optional JSON5
//! file, then the endpoints and scouting given on the command line.

use std::path::PathBuf;

use zenoh::Config;

/// The default endpoint of the server and the client: loopback, port 7447.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// How to set up a zenoh session.
#[derive(Debug, Clone, Default)]
pub struct ZenohOptions {
    /// A zenoh JSON5 configuration file, applied first.
    pub config_file: Option<PathBuf>,
    /// Endpoints to listen on (e.g. `tcp/127.0.0.1:7447`, `unixsock-stream//tmp/adrc.sock`).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting; off unless asked for.
    pub multicast_scouting: bool,
    /// Offer zenoh's low-latency unicast transport (and turn QoS off, which it
    /// requires). Negotiated: a peer that does not offer it gets the normal transport.
    pub lowlatency: bool,
    /// Clients only: spin on the reply instead of blocking (lowest latency, the
    /// client's core busy). Servers ignore it: zenoh's own threads serve them.
    pub busy_poll: bool,
}

/// A zenoh configuration error, naming what was wrong.
#[derive(Debug, thiserror::Error)]
#[error("zenoh configuration: {0}")]
pub struct ZenohConfigError(pub String);

fn endpoints_json(list: &[String]) -> String {
    serde_json::to_string(list).expect("a list of strings is JSON")
}

impl ZenohOptions {
    /// The configuration in `mode` (`peer` for the server, `client` for clients).
    pub fn config(&self, mode: &str) -> Result<Config, ZenohConfigError> {
        let mut config = match &self.config_file {
            Some(path) => Config::from_file(path)
                .map_err(|e| ZenohConfigError(format!("cannot read {}: {e}", path.display())))?,
            None => Config::default(),
        };
        let set = |config: &mut Config, key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| ZenohConfigError(format!("{key} = {value}: {e}")))
        };
        if self.config_file.is_none() {
            set(&mut config, "mode", format!("\"{mode}\""))?;
        }
        if !self.listen.is_empty() {
            set(&mut config, "listen/endpoints", endpoints_json(&self.listen))?;
        }
        if !self.connect.is_empty() {
            set(&mut config, "connect/endpoints", endpoints_json(&self.connect))?;
        }
        if self.config_file.is_none() || self.multicast_scouting {
            set(
                &mut config,
                "scouting/multicast/enabled",
                self.multicast_scouting.to_string(),
            )?;
        }
        if self.lowlatency {
            set(&mut config, "transport/unicast/lowlatency", "true".into())?;
            set(&mut config, "transport/unicast/qos/enabled", "false".into())?;
        }
        Ok(config)
    }
}
